"""`neon serve` over real HTTP on loopback: endpoints, wire formats, auth, limits, fuzzing."""

import json

import httpx
import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from serving_helpers import CAM, neon_serve, request, save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.server import PolicyWorker, build_app, serve

MSGPACK = {"Content-Type": "application/msgpack", "Accept": "application/msgpack"}


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    return save_tiny_checkpoint(tmp_path_factory.mktemp("ckpt"))


@pytest.fixture(scope="module")
def server(ckpt):
    with ServerThread(build_app(PolicyWorker(*load_policy(ckpt), str(ckpt)), max_body_mb=2)) as s:
        yield s


def post_json(server, doc, path="/predict", **kw):
    return httpx.post(f"{server.url}{path}", json=doc, timeout=30, **kw)


def test_health_describes_the_policy(server):
    h = httpx.get(f"{server.url}/health").json()
    assert h["status"] == "ok" and h["control_mode"] == "arms_only" and h["chunk_size"] == 16
    assert h["action_names"][0] == "kLeftShoulderPitch.q" and h["action_units"][0] == "rad"
    assert h["action_units"][-1] == "rad/s" and h["cameras"] == [CAM] and "version" in h


@pytest.mark.parametrize("encoding", ["png", "raw", "jpeg"])
def test_predict_in_json_and_msgpack_gives_the_same_chunk(server, encoding):
    httpx.post(f"{server.url}/reset")  # single frames feed the server's frame window: start it afresh
    as_json = post_json(server, request(encoding))
    assert as_json.status_code == 200, as_json.text
    body = msgpack.packb(request(encoding, binary=True), use_bin_type=True)
    httpx.post(f"{server.url}/reset")
    as_msgpack = httpx.post(f"{server.url}/predict", content=body, headers=MSGPACK, timeout=30)
    assert as_msgpack.headers["content-type"].startswith("application/msgpack")
    a, b = as_json.json(), msgpack.unpackb(as_msgpack.content)
    assert len(a["actions"]) == 16 and len(a["actions"][0]) == 17 and a["names"] == b["names"]
    assert a["actions"] == b["actions"]  # the same bytes decoded the same way


def test_a_frame_window_is_accepted_and_must_have_the_window_length(server):
    assert post_json(server, request(window=True)).status_code == 200
    doc = request(window=True)
    doc["observation"][CAM] = doc["observation"][CAM][:3]
    r = post_json(server, doc)
    assert r.status_code == 422 and r.json()["field"] == CAM and "4 frames" in r.json()["error"]


def test_reset_and_prometheus_metrics(server):
    from prometheus_client.parser import text_string_to_metric_families

    from lerobot_policy_neon.g1.embodiment import action_names
    from lerobot_policy_neon.g1.safety import SafetyConfig, SafetyLayer

    assert httpx.post(f"{server.url}/reset").json() == {"status": "reset"}
    before = _scrape(server, text_string_to_metric_families)
    assert post_json(server, request()).status_code == 200
    assert post_json(server, _bad(lambda d: d.pop("task"))).status_code == 422
    # a safety layer in the same process (as in deploy-sim) counts its interventions by kind
    SafetyLayer(action_names("arms_only"), SafetyConfig(fps=10)).estop()
    after = _scrape(server, text_string_to_metric_families)

    def grew(name, **labels):
        key = (name, tuple(sorted(labels.items())))
        return after.get(key, 0) - before.get(key, 0)

    assert grew("neon_requests_total", path="/predict", status="200") == 1
    assert grew("neon_requests_total", path="/predict", status="422") == 1
    assert grew("neon_errors_total") == 1
    assert grew("neon_predict_latency_seconds_count") == 2
    assert grew("neon_predict_latency_seconds_bucket", le="+Inf") == 2
    assert after[("neon_model_batches_total", (("size", "1"),))] >= 1
    assert grew("neon_safety_interventions_total", kind="estop") == 1


def _scrape(server, parse) -> dict:
    """GET /metrics parsed by prometheus-client's own text parser: {(sample, labels): value}."""
    r = httpx.get(f"{server.url}/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    return {(s.name, tuple(sorted(s.labels.items()))): s.value for fam in parse(r.text) for s in fam.samples}


def _bad(mutate):
    doc = request()
    mutate(doc)
    return doc


BAD = [
    (_bad(lambda d: d.pop("task")), "task"),
    (_bad(lambda d: d["observation"].pop(CAM)), CAM),
    (_bad(lambda d: d["observation"].pop("observation.state")), "observation.state"),
    (_bad(lambda d: d["observation"].__setitem__("observation.state", [0.0] * 5)), "observation.state"),
    (_bad(lambda d: d["observation"].__setitem__("observation.state", ["x"] * 17)), "observation.state"),
    (_bad(lambda d: d["observation"][CAM].__setitem__("encoding", "gif")), CAM),
    (_bad(lambda d: d["observation"][CAM].__setitem__("data", "!!notbase64")), CAM),
    (_bad(lambda d: d["observation"][CAM].__setitem__("data", "aGVsbG8=")), CAM),  # not an image
    (_bad(lambda d: d["observation"].__setitem__("observation.lidar", [1])), "observation.lidar"),
    (_bad(lambda d: d.__setitem__("rtc", {"prefix": [[0.0] * 3], "inference_delay": 1})), "rtc.prefix[0]"),
]


@pytest.mark.parametrize("doc,field", BAD, ids=[f for _, f in BAD])
def test_malformed_requests_get_a_4xx_naming_the_field(server, doc, field):
    r = post_json(server, doc)
    assert 400 <= r.status_code < 500 and r.json()["field"] == field, r.text


def test_transport_errors_are_4xx(server):
    assert (
        httpx.post(
            f"{server.url}/predict", content=b"{nope", headers={"Content-Type": "application/json"}
        ).status_code
        == 400
    )
    assert (
        httpx.post(f"{server.url}/predict", content=b"x", headers={"Content-Type": "text/xml"}).status_code
        == 415
    )
    assert httpx.post(f"{server.url}/predict", content=b"0" * (3 * 2**20)).status_code == 413  # over 2 MB
    assert httpx.get(f"{server.url}/nowhere").status_code == 404


def test_rtc_prefix_is_accepted_in_physical_units(server):
    doc = request()
    doc["rtc"] = {"prefix": [[0.2] * 17] * 8, "inference_delay": 2}
    r = post_json(server, doc)
    assert r.status_code == 200
    assert r.json()["actions"][0] == pytest.approx(
        [0.2] * 17, abs=1e-4
    )  # golf: the delayed steps are the prefix


def test_bearer_token_and_loopback_only_without_one(ckpt):
    with ServerThread(build_app(PolicyWorker(*load_policy(ckpt)), token="s3cret")) as s:
        assert post_json(s, request()).status_code == 401
        assert post_json(s, request(), headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert post_json(s, request(), headers={"Authorization": "Bearer s3cret"}).status_code == 200
    with pytest.raises(SystemExit, match="without --token"):
        serve(str(ckpt), host="0.0.0.0")


JSONISH = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=True)
    | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=4),
    max_leaves=12,
)
KEYS = st.sampled_from([CAM, "observation.state", "observation.audio", "observation.x", "task", "rtc"])


def _malformed():
    field_values = st.dictionaries(KEYS, JSONISH, max_size=4)
    docs = st.fixed_dictionaries(
        {"observation": field_values | JSONISH}, optional={"task": JSONISH, "rtc": JSONISH}
    )
    frames = st.fixed_dictionaries(
        {
            "encoding": st.sampled_from(["jpeg", "png", "raw", "bmp", 3]),
            "data": st.binary(max_size=64) | st.text(max_size=64),
            "shape": JSONISH | st.lists(st.integers(-5, 70000), max_size=4),
        }
    )
    with_frame = st.builds(
        lambda f, s, t: {"task": t, "observation": {CAM: f, "observation.state": s}},
        frames,
        JSONISH | st.lists(st.floats(), max_size=20),
        st.text(max_size=30),
    )
    raw = st.binary(max_size=200)
    return st.one_of(docs, with_frame, JSONISH, raw), st.sampled_from(["json", "msgpack", "raw"])


@settings(max_examples=10_000, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(body=_malformed()[0], kind=_malformed()[1])
def test_fuzz_ten_thousand_malformed_requests_never_5xx(server_for_fuzz, body, kind):
    client, url = server_for_fuzz
    if isinstance(body, bytes) or kind == "raw":
        data = body if isinstance(body, bytes) else repr(body).encode()
        headers = {"Content-Type": "application/octet-stream" if kind == "raw" else "application/json"}
    elif kind == "msgpack":
        data, headers = msgpack.packb(body, use_bin_type=True), {"Content-Type": "application/msgpack"}
    else:
        data = json.dumps(body, default=lambda b: b.decode("latin-1")).encode()  # bytes -> str (not base64)
        headers = {"Content-Type": "application/json"}
    r = client.post(f"{url}/predict", content=data, headers=headers)
    assert r.status_code < 500, (r.status_code, r.text, body)


@pytest.fixture(scope="module")
def server_for_fuzz(server):
    with httpx.Client(timeout=30) as client:
        yield client, server.url
        assert client.get(f"{server.url}/health").json()["status"] == "ok"  # still healthy afterwards


@pytest.mark.slow
def test_neon_serve_cli(ckpt):
    with neon_serve(f"--policy.path={ckpt}") as url:
        r = httpx.post(f"{url}/predict", json=request(), timeout=30)
        assert r.status_code == 200 and len(r.json()["actions"]) == 16


def test_server_timing_header_splits_the_request_time(server):
    from lerobot_policy_neon.serving.server import parse_server_timing

    r = post_json(server, request(window=True))
    timing = parse_server_timing(r.headers["Server-Timing"])
    assert list(timing) == ["read", "decode", "queue", "model", "encode"]
    assert all(v >= 0 for v in timing.values())
    assert abs(timing["model"] - r.json()["inference_ms"]) < 1e-3 and timing["decode"] > 0


def test_an_image_in_another_format_is_refused_naming_the_camera(server):
    import base64
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (64, 64)).save(buf, format="GIF")
    doc = request()
    doc["observation"][CAM] = {"encoding": "png", "data": base64.b64encode(buf.getvalue()).decode()}
    r = post_json(server, doc)
    assert r.status_code == 422 and r.json()["field"] == CAM and "GIF" in r.json()["error"]


def test_a_jpeg_declaring_more_pixels_than_the_limit_is_refused_before_decoding(server):
    import base64
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (64, 48)).save(buf, format="JPEG")
    data = bytearray(buf.getvalue())
    sof = data.index(b"\xff\xc0")
    data[sof + 5 : sof + 9] = (60000).to_bytes(2, "big") + (50000).to_bytes(2, "big")  # 9 GB of pixels
    doc = request()
    doc["observation"][CAM] = {"encoding": "jpeg", "data": base64.b64encode(bytes(data)).decode()}
    r = post_json(server, doc)
    assert r.status_code == 422 and r.json()["field"] == CAM and "50000x60000" in r.json()["error"]


def test_a_frame_of_another_size_is_resized_to_the_policys_as_pil_resizes_it(server):
    import base64

    import numpy as np
    from PIL import Image
    from serving_helpers import frame

    def raw_window(img: np.ndarray) -> dict:
        data = base64.b64encode(img.tobytes()).decode()
        doc = request(window=True)
        doc["observation"][CAM] = [{"encoding": "raw", "data": data, "shape": list(img.shape)}] * 4
        return doc

    big = np.ascontiguousarray(frame(seed=3, size=96)[:80])  # 80 x 96, not the policy's 64 x 64
    small = np.asarray(Image.fromarray(big).resize((64, 64), Image.Resampling.BILINEAR))
    got, ref = post_json(server, raw_window(big)), post_json(server, raw_window(small))
    assert got.status_code == 200 and got.json()["actions"] == ref.json()["actions"]
    assert got.json()["actions"] != post_json(server, raw_window(frame(seed=4))).json()["actions"]


def test_served_requests_show_in_a_recorded_live_view(ckpt, tmp_path):
    from rerun.experimental import RrdReader

    from lerobot_policy_neon.serving.live_view import LiveView

    view = LiveView(str(tmp_path / "serve.rrd"), "neon_serve")
    worker = PolicyWorker(*load_policy(ckpt), str(ckpt))
    with ServerThread(build_app(worker, view=view)) as s:
        assert post_json(s, request()).status_code == 200
    view.close()
    paths = set(RrdReader(str(tmp_path / "serve.rrd")).store().schema().entity_paths())
    cam = CAM.rsplit(".", 1)[-1]
    assert {f"/camera/{cam}", "/policy/chunk", "/policy/request_latency_ms"} <= paths
    assert {f"/joints/commanded/{n}" for n in worker.names} <= paths
    assert {f"/joints/measured/{n}" for n in worker.state_names} <= paths
