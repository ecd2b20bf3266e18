import json

import pytest
import torch

from lerobot_policy_neon.model.backbones import build_backbone, detect_family
from lerobot_policy_neon.model.backbones.qwen2_5_vl import QwenVideoBackbone
from lerobot_policy_neon.model.backbones.torchvision_cnn import TorchvisionBackbone

TEXT = ["push the red block", "go"]


def clip(b=2, t=4, v=1, size=56, seed=0):
    return torch.rand(b, t, v, 3, size, size, generator=torch.Generator().manual_seed(seed))


def qwen(**kw):
    torch.manual_seed(0)  # same random twin for every call (build_backbone seeds it the same way)
    bb = QwenVideoBackbone(
        "tiny:qwen2_5_vl", None, select_layer=kw.pop("select_layer", 2), image_size=56, **kw
    )
    return bb


def cnn():
    return TorchvisionBackbone("resnet18", "tiny:bert", pretrained=False)


@pytest.mark.parametrize("make", [qwen, cnn], ids=["qwen2_5_vl", "torchvision"])
def test_encode_shapes_mask_and_temporal_order(make):
    bb = make()
    frames = clip(v=2)
    tokens, mask = bb(frames, TEXT)
    assert tokens.shape[0] == 2 and tokens.shape[-1] == bb.hidden_size and mask.shape == tokens.shape[:2]
    assert mask.dtype == torch.bool and mask.any(1).all()
    rev, rmask = bb(frames.flip(1), TEXT)
    assert torch.equal(mask, rmask)
    assert (rev - tokens)[mask].abs().max() > 1e-4, "reversing the clip must change the features"
    assert not any(p.requires_grad for p in bb.parameters())


def test_frozen_backbone_stays_in_eval_mode():
    bb = cnn()
    bb.train()
    assert not bb.training and not any(m.training for m in bb.modules())


def test_qwen_mask_excludes_padding_and_prompt_prefix():
    bb = qwen()
    tokens, mask = bb(clip(), ["a much longer instruction for the first sample", "go"])
    assert mask[0].sum() > mask[1].sum()  # the short one is padded
    assert not mask[:, : bb._prefix_len].any()
    # padding must not change the real tokens of the short sample
    alone, amask = bb(clip()[1:], ["go"])
    n = amask[0].sum()
    torch.testing.assert_close(tokens[1][mask[1]][:n], alone[0][amask[0]], atol=1e-5, rtol=1e-4)


def test_qwen_truncated_equals_untruncated_at_select_layer():
    frames = clip()
    a, ma = qwen(select_layer=3)(frames, TEXT)
    b, mb = qwen(select_layer=3, truncate=False)(frames, TEXT)
    assert torch.equal(ma, mb)
    torch.testing.assert_close(a, b, atol=0, rtol=0)
    assert len(qwen(select_layer=3).model.language_model.layers) == 3


def test_qwen_select_layer_out_of_range():
    with pytest.raises(ValueError, match="select_layer=9"):
        qwen(select_layer=9)


def test_unknown_architecture_lists_supported(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"model_type": "llama"}))
    with pytest.raises(ValueError) as err:
        detect_family(str(tmp_path))
    assert "llama" in str(err.value) and "qwen2_5_vl" in str(err.value)


def test_unknown_tiny_and_torchvision_arch():
    with pytest.raises(ValueError, match="tiny:qwen2_5_vl"):
        detect_family("tiny:gpt")

    class Cfg:
        backbone, backbone_family, backbone_revision = "torchvision:vgg11", None, None
        text_encoder, pretrained_backbone_weights, token_pool = "tiny:bert", False, 1

    with pytest.raises(ValueError, match="mobilenet_v2"):
        build_backbone(Cfg)
