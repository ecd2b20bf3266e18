"""Narration and speech on the tiny twins (random weights, so the words are gibberish: these tests
check the path, not what is said): the narrator shares the backbone's weights, never changes an
action chunk, and `neon serve` answers the chunk without waiting for it, over real HTTP."""

import base64
import threading

import httpx
import msgpack
import numpy as np
import pytest
import torch
from helpers import CAM, live_batch, tiny_config
from serving_helpers import frame, neon_serve, request, save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.model.backbones import build_backbone
from lerobot_policy_neon.model.narration import OMNI_SAMPLE_RATE
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.client import NeonClient
from lerobot_policy_neon.serving.narration import wav_samples
from lerobot_policy_neon.serving.server import PolicyWorker, build_app

torch.set_num_threads(1)
MSGPACK = {"Content-Type": "application/msgpack", "Accept": "application/msgpack"}
SIZE = {"tiny:qwen2_5_vl": 56, "tiny:qwen3_vl": 64, "tiny:qwen2_5_omni": 56, "tiny:smolvlm": 64}
CODEC_SAMPLES = 2 * 240  # 2 mel frames per codec token, 240 samples per mel frame
SPEECH_TOKENS = 30


@pytest.fixture(scope="module")
def omni_ckpt(tmp_path_factory):
    return save_tiny_checkpoint(tmp_path_factory.mktemp("omni"), backbone="tiny:qwen2_5_omni", image_size=56)


def _load(ckpt, **over):
    return load_policy(ckpt, **({"speech_max_tokens": SPEECH_TOKENS, **over} if over else {}))


@pytest.mark.parametrize("backbone", sorted(SIZE))
def test_the_narrator_is_the_whole_model_over_the_backbones_own_weights(backbone):
    plain = build_backbone(tiny_config(backbone, image_size=SIZE[backbone]))
    bb = build_backbone(
        tiny_config(backbone, image_size=SIZE[backbone], narrate=True, narration_max_tokens=6)
    )
    frames = torch.rand(1, 4, 1, 3, SIZE[backbone], SIZE[backbone])
    before = bb(frames, ["touch the red block"])
    said = bb.narrator.narrate(frames, "touch the red block")
    assert isinstance(said.text, str) and 1 <= said.tokens <= 6 and said.audio is None
    again = bb(frames, ["touch the red block"])
    for a, b, c in zip(plain(frames, ["touch the red block"]), before, again, strict=True):
        assert torch.equal(a, b) and torch.equal(b, c)  # the same cut, untouched by narrating
    generator = {id(p) for p in bb.narrator.generator.parameters()}
    assert {id(p) for p in bb.parameters()} < generator  # shared tensors, plus the layers above the cut
    assert len(bb.text_model().layers) < bb.text_config().num_hidden_layers


def test_narrating_and_speaking_never_change_the_action_chunk(omni_ckpt):
    batch = live_batch(1, image=64)
    plain, pre, _ = _load(omni_ckpt)
    speaker, _, _ = _load(omni_ckpt, speech=True)
    assert speaker.config.narrate  # speech turns narration on
    with torch.no_grad():
        window = {k: (v[:, None].expand(-1, 4, -1, -1, -1) if k == CAM else v) for k, v in batch.items()}
        want = plain.predict_action_chunk(pre(dict(window)))
        first = speaker.predict_action_chunk(pre(dict(window)))
        said = speaker.narrate(pre(dict(window)), speech=True)
        after = speaker.predict_action_chunk(pre(dict(window)))
    assert torch.equal(want, first) and torch.equal(first, after)
    assert said.sample_rate == OMNI_SAMPLE_RATE and said.audio.dtype == np.float32
    codes = len(said.audio) / CODEC_SAMPLES
    assert codes == int(codes) and 1 <= codes < SPEECH_TOKENS  # whole codec tokens, within the cap
    assert np.abs(said.audio).max() <= 1.0


def test_options_that_cannot_work_are_refused_naming_them(omni_ckpt):
    with pytest.raises(ValueError, match="narrate=True.*torchvision"):
        build_backbone(tiny_config("tiny:torchvision", narrate=True))
    with pytest.raises(ValueError, match="speech=True needs the qwen2_5_omni"):
        build_backbone(tiny_config("tiny:qwen2_5_vl", image_size=56, speech=True))
    with pytest.raises(ValueError, match="speaker='Ethan' is not one of"):
        build_backbone(tiny_config("tiny:qwen2_5_omni", image_size=56, speech=True, speaker="Ethan"))
    policy, pre, _ = load_policy(omni_ckpt)
    with pytest.raises(ValueError, match="narrate=False: load it with narrate=True"):
        policy.narrate(pre(live_batch(1)))
    with pytest.raises(AttributeError, match="no field 'narrat'"):
        load_policy(omni_ckpt, narrat=True)


@pytest.fixture(scope="module")
def speaking_server(omni_ckpt):
    worker = PolicyWorker(*_load(omni_ckpt, speech=True), str(omni_ckpt))
    with ServerThread(build_app(worker)) as s:
        yield s, worker


def test_served_narration_comes_with_an_id_and_speech_decodes(speaking_server):
    server, _ = speaking_server
    doc = request(binary=True, window=True)
    plain = msgpack.unpackb(
        httpx.post(f"{server.url}/predict", content=msgpack.packb(doc), headers=MSGPACK).content
    )
    r = httpx.post(
        f"{server.url}/predict",
        content=msgpack.packb({**doc, "narrate": True, "speech": True}),
        headers=MSGPACK,
    )
    asked = msgpack.unpackb(r.content)
    assert r.status_code == 200 and asked["actions"] == plain["actions"] and "narration_id" in asked
    url = f"{server.url}/narration/{asked['narration_id']}"
    done = httpx.get(url, params={"wait": 60}, headers={"Accept": "application/msgpack"}, timeout=90)
    said = msgpack.unpackb(done.content)
    assert done.status_code == 200 and said["status"] == "done" and isinstance(said["narration"], str)
    samples, rate = wav_samples(said["narration_audio"])
    assert (
        rate == said["sample_rate"] == OMNI_SAMPLE_RATE and len(samples) % CODEC_SAMPLES == 0 and len(samples)
    )
    as_json = httpx.get(url, timeout=30).json()  # the same narration, audio as base64
    assert base64.b64decode(as_json["narration_audio"]) == said["narration_audio"]
    assert httpx.get(f"{server.url}/narration/n999", timeout=30).json()["field"] == "id"
    series = httpx.get(f"{server.url}/metrics", timeout=30).text
    assert 'path="/narration/{id}"' in series and "n999" not in series  # one series per endpoint


def test_the_chunk_is_answered_while_its_narration_is_still_being_made(omni_ckpt):
    """The narration is held back by an event (a stand-in for a slow narration on a big model)."""
    worker = PolicyWorker(*_load(omni_ckpt, narrate=True), str(omni_ckpt))
    release, real = threading.Event(), worker.narrate
    worker.narrate = lambda obs, speech: release.wait(60) and real(obs, speech)
    with ServerThread(build_app(worker)) as server:
        r = httpx.post(f"{server.url}/predict", json={**request(window=True), "narrate": True}, timeout=30)
        assert r.status_code == 200 and len(r.json()["actions"]) == 16
        job = r.json()["narration_id"]
        assert httpx.get(f"{server.url}/narration/{job}", timeout=30).status_code == 202  # still pending
        release.set()
        done = httpx.get(f"{server.url}/narration/{job}", params={"wait": 60}, timeout=90)
        assert done.status_code == 200 and "narration_audio" not in done.json()  # text only was asked


@pytest.mark.parametrize(
    "extra, field, says",
    [
        ({"speech": True}, "speech", "--speech"),
        ({"narrate": True}, "narrate", "--narrate"),
        ({"narrate": "yes"}, "narrate", "true or false"),
    ],
)
def test_a_server_without_the_option_answers_4xx_naming_it(extra, field, says, tmp_path):
    ckpt = save_tiny_checkpoint(tmp_path)
    with ServerThread(build_app(PolicyWorker(*load_policy(ckpt), str(ckpt)))) as server:
        r = httpx.post(f"{server.url}/predict", json={**request(), **extra}, timeout=30)
        assert r.status_code == 422 and r.json()["field"] == field and says in r.json()["error"]
        assert httpx.get(f"{server.url}/narration/n1", timeout=30).status_code == 404


def test_neon_serve_narrate_flag_loads_a_narrating_policy(omni_ckpt):
    with neon_serve(f"--policy.path={omni_ckpt}", "--narrate") as url:
        health = httpx.get(f"{url}/health").json()
        assert health["narrates"] and not health["speaks"]
        asked = httpx.post(
            f"{url}/predict", json={**request(window=True), "narrate": True}, timeout=60
        ).json()
        done = httpx.get(f"{url}/narration/{asked['narration_id']}", params={"wait": 60}, timeout=90)
        assert done.status_code == 200 and isinstance(done.json()["narration"], str)
        refused = httpx.post(f"{url}/predict", json={**request(window=True), "speech": True}, timeout=60)
        assert refused.status_code == 422 and refused.json()["field"] == "speech"


def test_the_client_asks_for_narration_and_saves_the_speech(speaking_server, tmp_path):
    server, _ = speaking_server
    client = NeonClient(server.url, "reach the red marker", timeout_s=30)
    try:
        actions = client.predict_chunk({CAM: frame()}, np.full(17, 0.1), narrate=True, speech=True)
        assert actions.shape == (16, 17)
        said = client.narration(wait_s=60)
        assert isinstance(said.text, str) and said.sample_rate == OMNI_SAMPLE_RATE
        samples, rate = wav_samples(said.save(tmp_path / "said.wav").read_bytes())
        assert rate == OMNI_SAMPLE_RATE and len(samples) > 0
        first = client.narration_id
        client.request_narration()  # the control loop's next chunk request carries it
        client.observe(0.0, {CAM: frame(1)}, np.full(17, 0.1))
        client.action(0.0)
        for _ in range(300):
            if client.narration_id != first:
                break
            threading.Event().wait(0.1)
        assert client.narration_id != first and client.narration(wait_s=60).audio is None
    finally:
        client.close()


def test_in_process_narration_of_live_frames_reads_the_window_without_feeding_it(omni_ckpt):
    policy, pre, _ = _load(omni_ckpt, narrate=True)
    obs = pre(live_batch(1, image=64, seed=1))  # another frame than the step's below
    assert policy.narrate(obs).tokens >= 1  # before any step: the frame stands for the whole window
    policy.select_action(pre(live_batch(1, image=64)))
    held = [f.clone() for f in policy._frames.picked()]
    queued = len(policy._action_queue)
    assert policy.narrate(obs).tokens >= 1
    assert len(policy._action_queue) == queued
    assert all(torch.equal(a, b) for a, b in zip(held, policy._frames.picked(), strict=True))


def test_an_omni_that_hears_narrates_with_the_audio_window_too():
    from test_audio import AUDIO, audio_config, tone

    from lerobot_policy_neon.modeling_neon import NeonPolicy

    cfg = audio_config(backbone="tiny:qwen2_5_omni", image_size=56, speech=True, speech_max_tokens=10)
    policy = NeonPolicy(cfg).eval()
    heard = {**live_batch(image=56), AUDIO: tone()}
    frames = torch.rand(1, 4, 1, 3, 56, 56)
    inputs = policy.model.backbone.answer_inputs(frames, "wave", heard[AUDIO][:1], "cpu")
    assert "input_features" in inputs  # the window went through Omni's audio feature extractor
    said = policy.narrate(heard, speech=True)
    assert said.tokens >= 1 and len(said.audio) % CODEC_SAMPLES == 0


def test_a_third_narration_in_progress_is_refused_and_old_ones_are_forgotten():
    import asyncio

    from lerobot_policy_neon.serving.narration_jobs import NarrationJobs, NarratorBusy

    release = threading.Event()
    jobs = NarrationJobs(lambda obs, speech: release.wait(30) and {"narration": obs["n"]}, keep=3)
    first, second = jobs.submit({"n": 1}, False), jobs.submit({"n": 2}, False)
    with pytest.raises(NarratorBusy, match="2 narrations already in progress"):
        jobs.submit({"n": 3}, False)
    assert asyncio.run(jobs.result(first, 0)) is None  # still being made
    release.set()
    assert asyncio.run(jobs.result(second, 10)) == {"narration": 2}
    for n in (4, 5, 6):  # one after another: each is done before the next
        assert asyncio.run(jobs.result(jobs.submit({"n": n}, False), 10)) == {"narration": n}
    with pytest.raises(KeyError):
        asyncio.run(jobs.result(first, 0))  # the oldest finished one made room
    jobs.shutdown()
