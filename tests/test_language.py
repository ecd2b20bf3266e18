"""The instruction reaches the decoder word by word, conditions the image tokens, and its phrasing
is varied in training; a policy that ignored the words could not pass these."""

import pytest
import torch
from helpers import CAM, live_batch, tiny_config

from lerobot_policy_neon.model.backbones.sentence_encoder import TINY_BERT, SentenceEncoder
from lerobot_policy_neon.model.fusion import LanguageFusion
from lerobot_policy_neon.modeling_neon import NeonPolicy


def test_word_tokens_are_padded_per_batch_and_pool_to_the_sentence_vector():
    enc = SentenceEncoder(TINY_BERT)
    texts = ["touch the red block", "tap it"]
    states, mask = enc.token_states(texts)
    lengths = [len(enc.tokenizer(t)["input_ids"]) for t in texts]
    assert mask.sum(1).tolist() == lengths and states.shape[:2] == (2, max(lengths))
    assert (states[1, lengths[1] :] == 0).all()
    pooled = torch.nn.functional.normalize(states[0, : lengths[0]].mean(0), dim=-1)
    torch.testing.assert_close(enc(texts)[0], pooled)


def test_backbone_keeps_words_apart_from_the_image_and_one_token_when_pooled():
    torch.manual_seed(0)
    policy = NeonPolicy(tiny_config())
    frames = torch.rand(2, 1, 1, 3, 64, 64)
    words = ["touch the red block", "touch the blue block"]
    img, img_mask, txt, txt_mask = policy.model.backbone.split(frames, words)
    img2, *_ = policy.model.backbone.split(frames, ["x", "y"])
    torch.testing.assert_close(img, img2)  # the image tokens do not depend on the words
    lengths = [len(policy.model.backbone.text.tokenizer(w)["input_ids"]) for w in words]
    assert txt_mask.sum(1).tolist() == lengths and txt.shape[1] == max(lengths) and img_mask.all()
    pooled = NeonPolicy(tiny_config(text_tokens=False))
    _, _, txt1, _ = pooled.model.backbone.split(frames, ["touch the red block", "tap"])
    assert txt1.shape[1] == 1


def test_block_projection_equals_the_full_projection_and_rephrasing_equals_decoding_afresh():
    """Training projects the CNN family's image tokens once, skipping the zero columns of the
    shared layout, and decodes them with each instruction; both must equal the plain computation."""
    torch.manual_seed(0)
    policy = NeonPolicy(tiny_config(language_fusion="query+film")).eval()
    model = policy.model
    for p in model.fusion.parameters():  # as if trained: the words scale, shift and condition
        p.data.normal_(0, 0.2)
    frames = torch.rand(2, 3, 1, 3, 64, 64)
    words = ["touch the red block", "tap the blue can now"]
    img, img_mask, txt, txt_mask = model.backbone.split(frames, words)
    projected_txt = model.token_proj(txt)  # the plain computation: all 512 columns, then fusion
    fused_img, _ = model.fusion(model.token_proj(img), projected_txt, txt_mask)
    full = torch.cat([fused_img, projected_txt], 1), torch.cat([img_mask, txt_mask], 1)
    blocks = model.with_words(
        model.window_tokens(model.backbone.window_features(frames)),
        *model.backbone.embed_text(words),
        torch.zeros(2, 17),
        None,
        {},
    )
    torch.testing.assert_close(blocks[0], full[0])
    torch.testing.assert_close(blocks[1], full[1])

    policy.train()  # in evaluation the CNN family streams its frames (tests/test_streamed_keys.py)
    batch = {CAM: frames[:, :, 0], "observation.state": torch.randn(2, 17), "task": words}
    (memory, _, cond), rephrase = policy._inputs_and_rephrase(batch)
    other = ["push the green block", "touch the red block"]
    again, afresh = rephrase(other), policy.decoder_inputs({**batch, "task": other})
    for a, b in zip(again, afresh, strict=True):
        torch.testing.assert_close(a, b)
    assert (again[2] - cond).abs().max() > 0  # the words do reach the conditioning
    torch.testing.assert_close(rephrase(words)[0], memory)


def test_sentence_token_is_the_encoders_sentence_embedding_and_training_can_hide_the_words():
    torch.manual_seed(0)
    policy = NeonPolicy(tiny_config(sentence_token=True, hide_words_prob=0.999))
    model = policy.model
    words = ["touch the red block", "tap it"]
    states, mask = model._text_states(words)
    lengths = [len(model.backbone.text.tokenizer(w)["input_ids"]) for w in words]
    assert states.shape[1] == max(lengths) + 1 and mask.sum(1).tolist() == [n + 1 for n in lengths]
    torch.testing.assert_close(states[:, -1], model.backbone.text(words))  # pooled, normalised

    frames = torch.rand(2, 2, 1, 3, 64, 64)
    img = model.window_tokens(model.backbone.window_features(frames))
    n_img, state = img.shape[1], torch.zeros(2, 17)
    for training, heard in ((True, [1, 1]), (False, [n + 1 for n in lengths])):
        model.train(training)
        _, memory_mask, _ = model.with_words(img, states, mask, state, None, {})
        assert memory_mask[:, n_img:].sum(1).tolist() == heard  # training: the sentence token alone
    with pytest.raises(ValueError, match="hide_words_prob=0.3 needs sentence_token=True"):
        tiny_config(hide_words_prob=0.3)


def test_fusion_starts_as_identity_learns_from_the_words_and_ignores_padding():
    torch.manual_seed(0)
    fusion = LanguageFusion("query+film+xattn", 16, 4)
    img, txt = torch.randn(2, 5, 16), torch.randn(2, 3, 16)
    mask = torch.tensor([[True, True, False], [True, True, True]])
    img0, cond0 = fusion(img, txt, mask)
    torch.testing.assert_close(cond0, torch.zeros(2, 16))
    plain = LanguageFusion("xattn", 16, 4)
    plain.load_state_dict({k: v for k, v in fusion.state_dict().items() if k.startswith(("attn", "mlp"))})
    torch.testing.assert_close(img0, plain(img, txt, mask)[0])  # film and query start as the identity
    opt = torch.optim.Adam(fusion.parameters(), lr=1e-2)
    for _ in range(30):  # ask for a conditioning of 1 and image tokens scaled by 2
        out, cond = fusion(img, txt, mask)
        loss = (out - 2 * img).square().mean() + (cond - 1).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    out, cond = fusion(img, txt, mask)
    assert (cond - cond0).abs().mean() > 0.3 and (out - img0).abs().mean() > 0.1
    txt_other = txt.clone()
    txt_other[0, 2] = 100.0  # a padded word changes nothing
    torch.testing.assert_close(fusion(img, txt_other, mask)[1], cond)
    with pytest.raises(ValueError, match=r"'film\+qery'"):
        LanguageFusion("film+qery", 16, 4)


def _train_on_words(fusion: str, steps: int = 120) -> float:
    """Identical frames and state; only the instruction says which of two chunks to output.
    Returns the trained policy's mean error relative to predicting the mean of both chunks."""
    torch.manual_seed(0)
    policy = NeonPolicy(tiny_config(language_fusion=fusion, hidden_dim=32, n_heads=4)).train()
    opt = torch.optim.Adam(policy.get_optim_params(), lr=2e-3)
    words = ["push the red block", "push the blue block"]
    target = torch.stack([torch.full((16, 17), 1.0), torch.full((16, 17), -1.0)])
    frames = torch.rand(1, 3, 64, 64).expand(2, -1, -1, -1)
    for _ in range(steps):
        batch = {
            CAM: frames[:, None],
            "observation.state": torch.zeros(2, 17),
            "task": words,
            "action": target,
        }
        loss, _ = policy.forward(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    policy.eval()
    live = live_batch(b=2)
    live[CAM] = frames
    live["observation.state"] = torch.zeros(2, 17)
    live["task"] = words
    chunk = policy.predict_action_chunk(live)
    return ((chunk - target).abs().mean() / target.abs().mean()).item()


def test_each_fusion_lets_the_words_choose_the_action():
    for fusion in ("query", "film", "xattn", "none"):
        assert _train_on_words(fusion) < 0.3, fusion  # predicting the mean of both would give 1.0


def test_training_swaps_phrasings_of_the_same_meaning_and_evaluation_never_does():
    policy = NeonPolicy(tiny_config(paraphrase_prob=1.0, paraphrases={"a red": ["b red", "c red"]}))
    policy.train()
    swapped = {policy._paraphrase(["a red", "other"])[0] for _ in range(30)}
    assert swapped == {"b red", "c red"} and policy._paraphrase(["other"]) == ["other"]
    policy.eval()
    assert policy._paraphrase(["a red"]) == ["a red"]


@pytest.mark.parametrize("negatives", [None, 2])
def test_instruction_contrast_pairs_other_meanings_and_opens_a_margin(negatives):
    from lerobot_policy_neon.model.contrast import wrong_instructions

    same = {"a red": ["b red"], "b red": ["a red"]}
    wrong, differs = wrong_instructions(["a red", "b red", "blue"], same)
    assert wrong == ["b red", "blue", "a red"] and differs.tolist() == [False, True, True]

    torch.manual_seed(0)
    cfg = tiny_config(
        hidden_dim=32,
        n_heads=4,
        language_contrast=1.0,
        language_contrast_margin=0.5,
        language_contrast_negatives=negatives,
    )
    policy = NeonPolicy(cfg).train()
    opt = torch.optim.Adam(policy.get_optim_params(), lr=2e-3)
    batch = {
        CAM: torch.rand(1, 1, 3, 64, 64).expand(2, -1, -1, -1, -1),
        "observation.state": torch.zeros(2, 17),
        "task": ["push the red block", "push the blue block"],
        "action": torch.stack([torch.full((16, 17), 1.0), torch.full((16, 17), -1.0)]),
    }
    _, info = policy.forward(batch)
    assert info["contrast"] > 0.4  # at first the words barely change the output: the hinge is ~ the margin
    for _ in range(120):
        loss, info = policy.forward(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert info["contrast"] < 0.05 and info["mse"] < 0.1
    with pytest.raises(ValueError, match="language_contrast_margin"):
        tiny_config(language_contrast_margin=0.0)


def test_other_meanings_pairs_every_sample_with_each_other_meaning_in_its_batch():
    from lerobot_policy_neon.model.contrast import other_meanings

    same = {"a red": ["b red"], "b red": ["a red"]}
    text = ["a red", "blue", "b red", "green"]
    rounds = other_meanings(text, same, k=5)
    # three meanings: two rounds; a red and b red are one meaning, said as the batch first said it
    assert rounds == [["blue", "green", "blue", "a red"], ["green", "a red", "green", "blue"]]
    assert other_meanings(text, same, k=1) == rounds[:1]
    assert other_meanings(["a red", "b red"], same, k=2) == []
    with pytest.raises(ValueError, match="language_contrast_negatives"):
        tiny_config(language_contrast_negatives=0)


def test_two_negatives_average_the_hinges_of_both_wrong_meanings():
    torch.manual_seed(0)
    policy = NeonPolicy(
        tiny_config(hidden_dim=32, n_heads=4, language_contrast=1.0, language_contrast_negatives=2)
    )
    opt = torch.optim.Adam(policy.get_optim_params(), lr=2e-3)
    words = ["push the red block", "push the green block", "push the blue block"]
    batch = {
        CAM: torch.rand(1, 1, 3, 64, 64).expand(3, -1, -1, -1, -1),
        "observation.state": torch.zeros(3, 17),
        "task": words,
        "action": torch.stack([torch.full((16, 17), v) for v in (1.0, 0.0, -1.0)]),
    }
    for _ in range(10):  # until the words change the output: at first every hinge is the margin
        loss, _ = policy.forward(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    _, info = policy.forward(batch)  # training mode (the contrast's), no phrasing swaps configured
    policy.config.language_contrast = 0.0  # the plain per-sample loss under any instruction
    with torch.no_grad():
        right = policy.forward(batch, reduction="none")[0]
        hinges = torch.stack(
            [
                torch.relu(
                    0.5
                    - (policy.forward({**batch, "task": words[r:] + words[:r]}, reduction="none")[0] - right)
                )
                for r in (1, 2)
            ]
        )
    assert not torch.allclose(hinges[0], hinges[1], atol=1e-3)  # the two wrong meanings differ
    assert info["contrast"] == pytest.approx(hinges.mean().item(), rel=1e-4)
