"""Single-frame requests build their caller's own frame window (`session`), over real HTTP on loopback."""

import base64

import httpx
import pytest
import torch
from serving_helpers import CAM, frame, save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.server import PolicyWorker, build_app
from lerobot_policy_neon.serving.sessions import SessionWindows
from lerobot_policy_neon.serving.wire import WireError


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    ckpt = save_tiny_checkpoint(tmp_path_factory.mktemp("ckpt"))
    with ServerThread(build_app(PolicyWorker(*load_policy(ckpt), str(ckpt)))) as s:
        yield s


def raw(seed: int) -> dict:
    img = frame(seed)
    return {"encoding": "raw", "data": base64.b64encode(img.tobytes()).decode(), "shape": list(img.shape)}


def ask(server, cam, session=None) -> list:
    doc = {"task": "reach the red marker", "observation": {CAM: cam, "observation.state": [0.1] * 17}}
    if session is not None:
        doc["session"] = session
    r = httpx.post(f"{server.url}/predict", json=doc, timeout=30)
    assert r.status_code == 200, r.text
    return r.json()["actions"]


def ask_window(server, seeds: list[int]) -> list:
    """The answer to a whole window of these frames (oldest first)."""
    return ask(server, [raw(s) for s in seeds])


def test_two_callers_sending_single_frames_keep_their_own_windows(server):
    httpx.post(f"{server.url}/reset")
    a, b = [10, 11, 12], [20, 21]
    ask(server, raw(a[0]), "a")
    ask(server, raw(b[0]), "b")
    ask(server, raw(a[1]), "a")
    ask(server, raw(b[1]), "b")
    got = ask(server, raw(a[2]), "a")
    # a's window after three frames: the first repeated at the start, as LeRobot pads; b's frames absent
    assert got == ask_window(server, [a[0], a[0], a[1], a[2]])
    assert got != ask_window(server, [a[0], b[0], a[1], b[1]])  # what one shared window would have held


def test_reset_of_one_session_leaves_the_others(server):
    httpx.post(f"{server.url}/reset")
    for s in (30, 31, 32):
        ask(server, raw(s), "a")
        ask(server, raw(s + 10), "b")
    r = httpx.post(f"{server.url}/reset", json={"session": "a"})
    assert r.json() == {"status": "reset", "sessions": 1}
    assert ask(server, raw(50), "a") == ask_window(server, [50] * 4)
    assert ask(server, raw(43), "b") == ask_window(server, [40, 41, 42, 43])


@pytest.mark.parametrize("bad", [7, "x" * 65, ["a"]])
def test_a_bad_session_is_a_422_naming_it(server, bad):
    doc = {"task": "t", "observation": {CAM: raw(0), "observation.state": [0.1] * 17}}
    r = httpx.post(f"{server.url}/predict", json={**doc, "session": bad}, timeout=30)
    assert r.status_code == 422 and r.json()["field"] == "session"
    r = httpx.post(f"{server.url}/reset", json={"session": bad}, timeout=30)
    assert r.status_code == 422 and r.json()["field"] == "session"


def test_the_least_recently_used_session_is_dropped_beyond_the_limit():
    windows = SessionWindows(["cam"], n_frames=2, stride=1, max_sessions=2)
    frame_of = lambda v: {"cam": torch.full((3, 2, 2), float(v))}  # noqa: E731
    windows.complete("a", frame_of(1))
    windows.complete("b", frame_of(2))
    windows.complete("a", frame_of(3))  # a is now the most recent
    windows.complete("c", frame_of(4))  # drops b
    assert len(windows) == 2
    firsts = lambda obs: [f[0, 0, 0].item() for f in obs["cam"]]  # noqa: E731 - the window, oldest first
    assert firsts(windows.complete("b", frame_of(5))) == [5.0, 5.0]  # b starts afresh
    assert firsts(windows.complete("c", frame_of(6))) == [4.0, 6.0]


def test_mixing_frames_and_windows_across_cameras_is_refused():
    windows = SessionWindows(["left", "right"], n_frames=2, stride=1)
    with pytest.raises(WireError, match="every camera"):
        windows.complete("", {"left": torch.zeros(3, 2, 2), "right": [torch.zeros(3, 2, 2)] * 2})
