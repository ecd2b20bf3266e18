"""`use_amp` on a CPU that would emulate bfloat16 is warned about at config time.

The CPU's features are patched (this machine has whichever it has): only the check is under test.
"""

import logging

import pytest
import torch

from lerobot_policy_neon.configuration_neon import NeonConfig


@pytest.fixture
def cpu_features(monkeypatch):
    def set_features(avx512_bf16: bool, amx: bool):
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx)

    return set_features


def _warnings(caplog) -> list[str]:
    return [
        r.getMessage() for r in caplog.records if r.levelno == logging.WARNING and "use_amp" in r.getMessage()
    ]


def test_use_amp_on_an_avx2_only_cpu_warns_and_names_the_remedy(cpu_features, caplog):
    cpu_features(avx512_bf16=False, amx=False)
    with caplog.at_level(logging.WARNING):
        config = NeonConfig(device="cpu", use_amp=True)
    (message,) = _warnings(caplog)
    assert "emulated" in message and "--policy.use_amp=false" in message
    assert config.use_amp  # the user's choice stands; it is only slow


@pytest.mark.parametrize(
    "avx512_bf16, amx, use_amp", [(True, False, True), (False, True, True), (False, False, False)]
)
def test_no_warning_where_bfloat16_is_native_or_amp_is_off(cpu_features, caplog, avx512_bf16, amx, use_amp):
    cpu_features(avx512_bf16=avx512_bf16, amx=amx)
    with caplog.at_level(logging.WARNING):
        NeonConfig(device="cpu", use_amp=use_amp)
    assert _warnings(caplog) == []
