"""benchmarks/instruction_embeddings.py: the colour / phrasing variance split behind the push_color figures."""

import json
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from instruction_embeddings import variance_shares  # noqa: E402


def test_the_split_attributes_variance_to_what_varies():
    torch.manual_seed(0)
    colour_only = torch.randn(1, 3, 8).expand(3, 3, 8)  # every template embeds a colour identically
    assert variance_shares(colour_only) == {"colour_share": 1.0, "template_share": 0.0}
    template_only = torch.randn(3, 1, 8).expand(3, 3, 8)
    assert variance_shares(template_only) == {"colour_share": 0.0, "template_share": 1.0}
    mixed = variance_shares(torch.randn(3, 1, 8) + 0.1 * torch.randn(1, 3, 8))
    assert mixed["template_share"] > mixed["colour_share"]


def test_cli_reports_every_instruction_with_an_offline_encoder(monkeypatch, capsys):
    import instruction_embeddings

    monkeypatch.setattr(sys, "argv", ["instruction_embeddings.py", "--text-encoder", "tiny:bert"])
    instruction_embeddings.main()
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["instructions"] == 9 and 0 <= report["colour_share"] <= 1
