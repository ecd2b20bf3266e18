"""Every backbone family through its tiny random twin (built in code) and the real from_pretrained
path (a twin saved to disk and loaded back the way a user loads a Hub checkpoint)."""

import json

import pytest
import torch

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.model.backbones import _hf_family_class, build_backbone, detect_family
from lerobot_policy_neon.model.backbones.hf_base import loading_kwargs
from lerobot_policy_neon.model.backbones.torchvision_cnn import TorchvisionBackbone

TEXT = ["push the red block", "go"]
HF_FAMILIES = ["qwen2_5_vl", "qwen3_vl", "qwen2_5_omni", "smolvlm"]
SIZE = {"qwen2_5_vl": 56, "qwen3_vl": 64, "qwen2_5_omni": 56, "smolvlm": 64}


def clip(b=2, t=4, v=1, size=56, seed=0):
    return torch.rand(b, t, v, 3, size, size, generator=torch.Generator().manual_seed(seed))


def twin(family, **kw):
    torch.manual_seed(0)  # same random twin for every call (build_backbone seeds it the same way)
    cls = _hf_family_class(family)
    return cls(cls.tiny_id, None, kw.pop("select_layer", None), image_size=SIZE[family], **kw)


def cnn():
    return TorchvisionBackbone("resnet18", "tiny:bert", pretrained=False)


def frames_for(bb, **kw):
    return clip(size=SIZE.get(getattr(bb, "family", ""), 56), **kw)


@pytest.mark.parametrize("family", [*HF_FAMILIES, "torchvision"])
def test_encode_shapes_mask_and_temporal_order(family):
    bb = cnn() if family == "torchvision" else twin(family)
    frames = frames_for(bb, v=2)
    tokens, mask = bb(frames, TEXT)
    assert tokens.shape[0] == 2 and tokens.shape[-1] == bb.hidden_size and mask.shape == tokens.shape[:2]
    assert mask.dtype == torch.bool and mask.any(1).all()
    rev, rmask = bb(frames.flip(1), TEXT)
    assert torch.equal(mask, rmask)
    assert (rev - tokens)[mask].abs().max() > 1e-4, "reversing the clip must change the features"
    assert not any(p.requires_grad for p in bb.parameters())


@pytest.mark.parametrize("family", HF_FAMILIES)
def test_mask_excludes_padding_and_prompt_prefix(family):
    bb = twin(family)
    frames = frames_for(bb)
    tokens, mask = bb(frames, ["a much longer instruction for the first sample", "go"])
    assert mask[0].sum() > mask[1].sum()  # the short one is padded
    real = bb._token_mask(torch.ones_like(mask, dtype=torch.long))
    assert not real[:, : bb._prefix_len].any()  # chat prefix out
    # padding must not change the real tokens of the short sample
    alone, amask = bb(frames[1:], ["go"])
    torch.testing.assert_close(tokens[1][mask[1]], alone[0][amask[0]], atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("family", HF_FAMILIES)
def test_truncated_equals_untruncated_at_select_layer(family):
    a_bb = twin(family, select_layer=3)
    frames = frames_for(a_bb)
    a, ma = a_bb(frames, TEXT)
    b, mb = twin(family, select_layer=3, truncate=False)(frames, TEXT)
    assert torch.equal(ma, mb)
    torch.testing.assert_close(a, b, atol=0, rtol=0)
    assert len(a_bb.text_model().layers) == 3


def test_select_layer_out_of_range_and_below_deepstack():
    with pytest.raises(ValueError, match="select_layer=9"):
        twin("qwen2_5_vl", select_layer=9)
    with pytest.raises(ValueError, match="qwen3_vl needs >= 2"):  # DeepStack feeds decoder layer 1
        twin("qwen3_vl", select_layer=1)


def test_omni_hears_the_audio_window_through_its_own_tower():
    bb = twin("qwen2_5_omni")
    frames = frames_for(bb)
    audio = torch.randn(2, 6400, generator=torch.Generator().manual_seed(0)) * 0.1  # 0.4 s at 16 kHz
    silent, smask = bb(frames, TEXT)
    heard, hmask = bb(frames, TEXT, audio)
    assert hmask.sum() > smask.sum()  # audio tokens joined the video's
    other, _ = bb(frames, TEXT, audio.flip(1))
    assert (heard - other)[hmask].abs().max() > 1e-5, "the audio content must reach the features"


@pytest.mark.parametrize("family", HF_FAMILIES)
def test_from_pretrained_path_detects_the_family_and_matches_the_twin(family, tmp_path):
    """A user's Hub checkpoint goes through AutoConfig -> family -> from_pretrained; a saved twin
    stands in for the download (no hub here)."""
    cls = _hf_family_class(family)
    torch.manual_seed(0)
    proc = cls.tiny_processor()
    cls.model_class._from_config(cls.tiny_config(proc)).save_pretrained(tmp_path)
    proc.save_pretrained(tmp_path)
    assert detect_family(str(tmp_path)) == family
    cfg = NeonConfig(
        backbone=str(tmp_path),
        image_size=SIZE[family],
        backbone_attn_implementation="sdpa",
        backbone_device_map="cpu",
        select_layer=2,
    )
    loaded = build_backbone(cfg)
    assert loaded.pretrained_source and loaded.code_built_processor() is None
    ref = twin(family, select_layer=2)
    ref.load_state_dict(loaded.state_dict())
    ref.processor = loaded.processor  # AutoProcessor may pick another backend (PIL) than the twin's
    frames = frames_for(ref)
    a, ma = loaded(frames, TEXT)
    b, mb = ref(frames, TEXT)
    assert torch.equal(ma, mb)
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)


def test_attention_kernels_give_the_same_fp32_features():
    frames = clip()
    a, _ = twin("qwen2_5_vl", attn_implementation="eager")(frames, TEXT)
    b, _ = twin("qwen2_5_vl", attn_implementation="sdpa")(frames, TEXT)
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)


def test_quantisation_needs_bitsandbytes_and_says_so():
    try:
        import bitsandbytes  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install bitsandbytes"):
            loading_kwargs("bfloat16", "auto", "4bit", None)
    else:
        kw = loading_kwargs("bfloat16", "auto", "4bit", "sdpa")
        assert kw["quantization_config"].load_in_4bit and kw["device_map"] == "auto"
    with pytest.raises(ValueError, match="backbone_quantization"):
        NeonConfig(backbone_quantization="3bit")


def test_unknown_architecture_lists_supported(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"model_type": "llama"}))
    with pytest.raises(ValueError) as err:
        detect_family(str(tmp_path))
    for name in ("llama", "qwen2_5_vl", "qwen3_vl", "qwen2_5_omni", "smolvlm"):
        assert name in str(err.value)


def test_frozen_backbone_stays_in_eval_mode():
    bb = cnn()
    bb.train()
    assert not bb.training and not any(m.training for m in bb.modules())


def test_stride16_tap_halves_the_token_stride_of_the_same_trunk():
    """mobilenet_v2_s16 (the CPU preset) is MobileNetV2 cut before its last downsampling: a 128 px
    frame gives 8x8 tokens of the 96-channel stage instead of 4x4 of the 1280-channel head, and the
    cut trunk is the full one's prefix (same weights, same activations up to the cut)."""
    torch.manual_seed(0)
    full = TorchvisionBackbone("mobilenet_v2", "tiny:bert", pretrained=False)
    cut = TorchvisionBackbone("mobilenet_v2_s16", "tiny:bert", pretrained=False)
    cut.trunk.load_state_dict(full.trunk[:14].state_dict())
    frames = torch.rand(2, 1, 3, 128, 128)
    assert full.encode_frames(frames).shape == (2, 1, 16, 1280)
    feats = cut.encode_frames(frames)
    assert feats.shape == (2, 1, 64, 96) and cut.hidden_size == 96 + 32 + cut.c_text
    x = (frames[:, 0] - full.mean) / full.std
    expected = full.trunk[:14](x).flatten(2).transpose(1, 2)
    torch.testing.assert_close(feats[:, 0], expected)


def test_unknown_tiny_and_torchvision_arch():
    with pytest.raises(ValueError, match="tiny:qwen2_5_vl"):
        detect_family("tiny:gpt")

    class Cfg:
        backbone, backbone_family, backbone_revision = "torchvision:vgg11", None, None
        text_encoder, pretrained_backbone_weights, token_pool, text_tokens = "tiny:bert", False, 1, True
        narrate = False

    with pytest.raises(ValueError, match="mobilenet_v2"):
        build_backbone(Cfg)


def _save_full_omni(path):
    """A whole Qwen2.5-Omni (thinker + talker + token2wav + voices), tiny, as the Hub checkpoints ship it."""
    from transformers import Qwen2_5OmniForConditionalGeneration

    cls = _hf_family_class("qwen2_5_omni")
    torch.manual_seed(0)
    proc = cls.tiny_processor()
    full = Qwen2_5OmniForConditionalGeneration(cls.tiny_speech_config(cls.tiny_config(proc)))
    full.save_pretrained(path)
    proc.save_pretrained(path)
    torch.save(cls.tiny_speakers(full.config), path / "spk_dict.pt")
    return full


def test_omni_checkpoint_loads_the_thinker_only(tmp_path):
    full = _save_full_omni(tmp_path)
    assert detect_family(str(tmp_path)) == "qwen2_5_omni"
    bb = build_backbone(NeonConfig(backbone=str(tmp_path), image_size=56, select_layer=2))
    names = [n for n, _ in bb.named_modules()]
    assert not any("talker" in n or "token2wav" in n for n in names)
    for key, value in bb.model.model.state_dict().items():  # the language model came from thinker.*
        if key.startswith("layers.") or key.startswith("embed"):
            torch.testing.assert_close(value, full.thinker.model.state_dict()[key], atol=0, rtol=0)


def test_omni_checkpoint_with_speech_loads_talker_and_voices_beside_the_cut_thinker(tmp_path):
    full = _save_full_omni(tmp_path)
    bb = build_backbone(
        NeonConfig(backbone=str(tmp_path), image_size=56, select_layer=2, speech=True, speech_max_tokens=20)
    )
    assert not any("talker" in n or "token2wav" in n for n, _ in bb.named_modules())  # not the policy's
    assert bb.narrator.speaks and bb.narrator.speaker == "tiny"  # the checkpoint's only voice
    talker = bb.narrator.generator.talker.state_dict()
    for key, value in full.talker.state_dict().items():
        torch.testing.assert_close(talker[key], value, atol=0, rtol=0)
    said = bb.narrator.narrate(torch.rand(1, 4, 1, 3, 56, 56), "wave hello", speech=True)
    assert said.audio is not None and len(said.audio) > 0


@pytest.mark.parametrize("family", HF_FAMILIES)
def test_vision_only_features_skip_every_decoder_layer(family):
    bb = twin(family, features="vision")
    assert len(bb.text_model().layers) == 0
    frames = frames_for(bb, v=2)
    tokens, mask = bb(frames, TEXT)
    assert tokens.shape[-1] == bb.hidden_size and mask.shape == tokens.shape[:2]
    long_text, lmask = bb(frames, ["a longer instruction than before", "go"])
    assert lmask[0].sum() > mask[0].sum() and lmask[1].sum() == mask[1].sum()  # the instruction's tokens
    rev, _ = bb(frames.flip(1), TEXT)
    assert (rev - tokens)[mask].abs().max() > 1e-4, "reversing the clip must change the features"
    with pytest.raises(ValueError, match="leave select_layer unset"):
        twin(family, features="vision", select_layer=2)


def test_qwen3_keeps_the_frame_resolution_across_the_clip():
    """Qwen3-VL's video pixel budget spans all frames; each frame must keep image_size^2 pixels."""
    bb = twin("qwen3_vl")
    grid = bb.model_inputs(clip(t=4, size=64), ["go", "go"], None)["video_grid_thw"]
    assert grid[0].tolist() == [2, 4, 4]  # 4 frames -> 2 temporal patches of 4x4 (64 px / 16 px patches)
