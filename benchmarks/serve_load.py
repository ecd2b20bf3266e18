"""Load on `neon serve` over loopback: concurrent clients, latency, throughput, server overhead.

    python benchmarks/serve_load.py [--clients 8] [--seconds 60] [--rounds 10] [--quick]

Serves the CPU preset's architecture (random decoder: speed does not depend on training) at 224 px
with `neon serve` in its own process, as deployed, and sends one 224x224 ego-camera frame rendered
by our sim + state per request (msgpack). First one client measures the server's own overhead per
request: round trip minus the model time the server reports for that request (stacking and scaling
the frame window, pre-processing, policy, post-processing: what an in-process caller runs too). The
payloads, sent in interleaved rounds so a slow spell of the machine hits them alike: the frame as
JPEG, as raw uint8 pixels, and as a JPEG of uniform noise (JPEG's worst case), each from a minimal
client (the standard library's http.client, one kept-alive connection), and the JPEG frame from
httpx (NeonClient's transport); and, for scale, the same request to a bare aiohttp server that
only hands a pre-decoded window to the same model thread (`serve_floor`: this machine's floor for
any HTTP server with a model thread). In-process `predict_action_chunk` on the same observation is
timed in every round for reference (this machine slows down under sustained load). Then N httpx clients hammer the server for the given time, each sending
the whole 4-frame JPEG window of sim frames as `NeonClient` does, with one frame per request that
neither it nor any other client sent before (`robot_windows`): once with micro-batching off
(`--max-batch 1`) and once with it on (`--max-batch N`), same payloads. The overhead phase sends
the same frame each time: the server then encodes no frame, and what it measures (round trip minus
model time) does not depend on that.
Last line: JSON with the headline figures.
"""

from __future__ import annotations

import argparse
import contextlib
import http.client
import io
import json
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator

import httpx
import msgpack
import numpy as np
import torch
from PIL import Image

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors
from lerobot_policy_neon.serving.background import free_port
from lerobot_policy_neon.serving.batching import model_thread
from lerobot_policy_neon.serving.server import PolicyWorker, parse_server_timing
from lerobot_policy_neon.serving.wire import decode_body

CAM = "observation.images.ego_view"
HEADERS = {"Content-Type": "application/msgpack", "Accept": "application/msgpack"}
PARTS = ("read", "decode", "queue", "encode")  # the server's Server-Timing parts besides "model"


def checkpoint(backbone: str, image: int, out: str) -> str:
    from lerobot.configs.types import FeatureType, PolicyFeature

    inp = {
        CAM: PolicyFeature(FeatureType.VISUAL, (3, image, image)),
        "observation.state": PolicyFeature(FeatureType.STATE, (17,)),
    }
    cfg = NeonConfig(
        backbone=backbone,
        image_size=image,
        device="cpu",
        input_features=inp,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (17,))},
    )
    torch.manual_seed(0)
    ones = np.ones(17, np.float32)
    stats = {k: {"mean": ones * 0, "std": ones} for k in ("observation.state", "action")}
    pre, post = make_neon_pre_post_processors(cfg, stats)
    for obj in (NeonPolicy(cfg).eval(), pre, post):
        obj.save_pretrained(out)
    return out


def sim_frames(image: int, n: int) -> list[np.ndarray]:
    """`n` consecutive ego-camera frames of the push task, rendered by our sim: what a robot sends."""
    from lerobot_policy_neon.sim.env import NeonG1Env

    env = NeonG1Env(task="push", image_size=image)
    obs, _ = env.reset(seed=0)
    frames = [obs["pixels"]["ego_view"]]
    while len(frames) < n:  # hold the pose: the action is the joint targets, the state their positions
        obs, *_ = env.step(obs["agent_pos"].astype(np.float32))
        frames.append(obs["pixels"]["ego_view"])
    env.close()
    return frames


def noise_frames(image: int, n: int) -> list[np.ndarray]:
    """Uniform noise: the worst case for JPEG (nothing compresses)."""
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (image, image, 3), dtype=np.uint8) for _ in range(n)]


def frame_doc(pixels: np.ndarray, encoding: str = "jpeg") -> dict:
    """One frame on the wire: JPEG (quality 90) or raw uint8 pixels."""
    if encoding == "raw":
        return {"encoding": "raw", "data": pixels.tobytes(), "shape": list(pixels.shape)}
    buf = io.BytesIO()
    Image.fromarray(pixels).save(buf, format="JPEG", quality=90)
    return {"encoding": "jpeg", "data": buf.getvalue()}


def body(frames: list[np.ndarray], encoding: str = "jpeg") -> bytes:
    """One frame (the server's frame window advances) or, given several, the whole window."""
    return window_body([frame_doc(f, encoding) for f in frames])


def window_body(docs: list[dict]) -> bytes:
    cam = docs[0] if len(docs) == 1 else docs
    doc = {"task": "push the block to the goal", "observation": {CAM: cam, "observation.state": [0.0] * 17}}
    return msgpack.packb(doc, use_bin_type=True)


ROBOT_WINDOWS = 400  # per client: more than a run of --seconds 60 sends here, so none is sent twice


def neon_serve(ckpt: str, max_batch: int = 1, queue_size: int = 8) -> list[str]:
    cmd = [sys.executable, "-m", "lerobot_policy_neon.cli", "serve", f"--policy.path={ckpt}"]
    return cmd + [f"--max-batch={max_batch}", f"--queue-size={queue_size}"]


@contextlib.contextmanager
def served(cmd: list[str]) -> Iterator[str]:
    """A server command (it takes --port) on a free loopback port in its own process; yields its URL."""
    port = free_port()
    proc = subprocess.Popen([*cmd, f"--port={port}"], stdout=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                httpx.get(f"{url}/health").raise_for_status()
                break
            except httpx.HTTPError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"{cmd[2]} did not come up (exit code {proc.poll()})") from None
                time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        proc.wait(30)


def serve_floor(ckpt: str, port: int) -> None:
    """The least an HTTP server with a model thread costs here: aiohttp, one hop to a model thread
    running the same policy call on a 4-frame window decoded at start-up (`PolicyWorker.predict`:
    stacking, scaling, pre, policy, post), the answer in msgpack. No decoding, validation, sessions,
    metrics or queue limit. Its overhead is this machine's floor for any such server."""
    import asyncio

    from aiohttp import web

    model = model_thread()  # as neon serve: the thread that loads the policy runs it
    policy, pre, post = model.submit(load_policy, ckpt).result()
    worker = PolicyWorker(policy, pre, post, ckpt)
    size, n = policy.config.image_size, policy.config.n_obs_frames
    frame = torch.from_numpy(np.zeros((3, size, size), np.uint8))  # numpy: no torch kernel on this thread
    obs = {CAM: [frame] * n, "observation.state": torch.from_numpy(np.zeros(17, np.float32))}
    obs["task"] = "push the block to the goal"

    async def predict(request: web.Request) -> web.Response:
        await request.read()
        out = await asyncio.get_running_loop().run_in_executor(model, worker.predict, dict(obs))
        return web.Response(body=msgpack.packb(out), content_type=HEADERS["Accept"])

    async def health(_: web.Request) -> web.Response:
        return web.json_response({"status": "ok"})

    app = web.Application(client_max_size=2**24)
    app.router.add_post("/predict", predict)
    app.router.add_get("/health", health)
    web.run_app(app, host="127.0.0.1", port=port, print=None, access_log=None)


def robot_windows(frames: list[np.ndarray], robots: int, n: int) -> list[list[bytes]]:
    """Per robot, `n` sliding 4-frame JPEG windows, one new frame per request, as NeonClient sends:
    the sim frames with a small corner patch that differs per robot and per frame, so no two robots
    send the same frame and every request brings one frame the server has not encoded (it keeps the
    features of frames it has seen, model/frame_memo.py: the same payload sent again would cost it
    no backbone work at all)."""
    t = len(frames)
    out = []
    for r in range(robots):
        docs = []
        for i in range(n + t - 1):
            pixels = frames[i % t].copy()
            pixels[:4, :4] = [r * 37 % 256, i % 256, i // 256 % 256]
            docs.append(frame_doc(pixels))
        out.append([window_body(docs[i : i + t]) for i in range(n)])
    return out


def load(ckpt: str, payloads: list[list[bytes]], seconds: float, max_batch: int) -> dict:
    """One thread per robot posts its payloads in turn, back to back for `seconds` (cycling when they
    run out); latencies, errors, throughput."""
    clients = len(payloads)
    latencies, errors, lock = [], [], threading.Lock()
    with served(neon_serve(ckpt, max_batch, queue_size=max(8, clients))) as base:
        url = f"{base}/predict"
        stop_at = time.perf_counter() + seconds

        def hammer(mine: list[bytes]):
            with httpx.Client(headers=HEADERS, timeout=60) as c:
                i = 0
                while time.perf_counter() < stop_at:
                    t = time.perf_counter()
                    try:
                        ok = c.post(url, content=mine[i % len(mine)]).status_code == 200
                        i += 1
                    except httpx.HTTPError:
                        ok = False
                    with lock:
                        (latencies if ok else errors).append(time.perf_counter() - t)

        threads = [threading.Thread(target=hammer, args=(mine,)) for mine in payloads]
        t0 = time.perf_counter()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        wall = time.perf_counter() - t0
        batches = model_batches(httpx.get(f"{base}/metrics").text)
    return {
        "seconds": round(wall, 1),
        "requests": len(latencies),
        "errors": len(errors),
        "latency_ms_p50": ms(latencies, 0.5) if latencies else None,
        "latency_ms_p99": ms(latencies, 0.99) if latencies else None,
        "throughput_rps": round(len(latencies) / wall, 2),
        "mean_batch": round(sum(k * n for k, n in batches.items()) / max(1, sum(batches.values())), 2),
    }


class StdlibClient:
    """The least a client can do: http.client on one kept-alive connection."""

    def __init__(self, base: str):
        host, port = base.removeprefix("http://").split(":")
        self.conn = http.client.HTTPConnection(host, int(port), timeout=60)

    def post(self, payload: bytes) -> tuple[bytes, str]:
        self.conn.request("POST", "/predict", body=payload, headers=HEADERS)
        r = self.conn.getresponse()
        data = r.read()
        if r.status != 200:
            raise RuntimeError(f"/predict answered {r.status}: {data[:200]!r}")
        return data, r.getheader("Server-Timing")

    def close(self) -> None:
        self.conn.close()


class HttpxClient:
    def __init__(self, base: str):
        self.url, self.http = f"{base}/predict", httpx.Client(headers=HEADERS, timeout=60)

    def post(self, payload: bytes) -> tuple[bytes, str]:
        r = self.http.post(self.url, content=payload).raise_for_status()
        return r.content, r.headers["Server-Timing"]

    def close(self) -> None:
        self.http.close()


def overhead(
    ckpt: str,
    variants: dict[str, tuple[str, type, bytes]],
    rounds: int,
    requests: int,
    in_process: Callable[[], float],
) -> tuple[dict, list[float]]:
    """One client at a time, back to back, the variants (server, client, payload) interleaved round by
    round: round trip, the overhead (round trip minus the model time the server reports) and, from
    `neon serve`, its Server-Timing parts. Each round also times `in_process` (seconds per call):
    this machine's speed drifts with its load history, so the reference is measured alongside."""
    rows: dict[str, list[tuple[float, float, dict]]] = {name: [] for name in variants}
    round_p50: dict[str, list[float]] = {name: [] for name in variants}
    reference: list[float] = []
    floor_cmd = [sys.executable, __file__, "--serve-floor", ckpt]
    with served(neon_serve(ckpt)) as neon, served(floor_cmd) as floor:
        for _ in range(rounds):
            reference += [in_process() for _ in range(requests)]
            for name, (server, client_type, payload) in variants.items():
                client, got = client_type(neon if server == "neon" else floor), []
                client.post(payload)  # connect and warm up outside the timing
                for _ in range(requests):
                    t = time.perf_counter()
                    data, timing = client.post(payload)
                    rt = time.perf_counter() - t
                    inference_s = msgpack.unpackb(data)["inference_ms"] / 1e3
                    got.append((rt, inference_s, parse_server_timing(timing or "")))
                client.close()
                rows[name] += got
                round_p50[name].append(statistics.median(rt - m for rt, m, _ in got))
    report = {}
    for name, got in rows.items():
        over = [rt - m for rt, m, _ in got]
        report[name] = {
            "payload_kb": round(len(variants[name][2]) / 1024, 1),
            "round_trip_ms_p50": ms([rt for rt, _, _ in got], 0.5),
            "server_model_ms_p50": ms([m for _, m, _ in got], 0.5),
            "server_overhead_ms_p50": ms(over, 0.5),
            "server_overhead_ms_p99": ms(over, 0.99),
            "server_overhead_ms_round_p50_min": ms(round_p50[name], 0.0),
            "server_overhead_ms_round_p50_max": ms(round_p50[name], 1.0),
        }
        if variants[name][0] == "neon":
            parts = {
                f"overhead_{p}_ms_p50": round(statistics.median(t[p] for _, _, t in got), 3) for p in PARTS
            }
            report[name].update(parts)
    return report, reference


def model_batches(prometheus: str) -> dict[int, int]:
    """{batch size: forwards} from the server's neon_model_batches_total counters."""
    found = re.findall(r'neon_model_batches_total\{size="(\d+)"\} (\d+)', prometheus)
    return {int(k): int(n) for k, n in found}


def ms(xs: list[float], q: float) -> float:
    return round(1e3 * float(np.quantile(xs, q)), 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--rounds", type=int, default=10, help="interleaved rounds of the overhead measurement")
    ap.add_argument("--overhead-requests", type=int, default=20, help="requests per variant and round")
    ap.add_argument("--backbone", default="torchvision:mobilenet_v2")
    ap.add_argument("--image-size", type=int, default=224)
    ap.add_argument("--quick", action="store_true", help="a few requests per phase: checks the script runs")
    ap.add_argument("--serve-floor", metavar="CHECKPOINT", help=argparse.SUPPRESS)  # see serve_floor
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve_floor:
        return serve_floor(args.serve_floor, args.port)
    if args.quick:
        args.seconds, args.rounds, args.overhead_requests, args.clients = 2, 1, 3, 2
    torch.set_num_threads(2)
    ref = model_thread()  # this process's torch work runs on one thread too, as in neon serve
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = ref.submit(checkpoint, args.backbone, args.image_size, tmp).result()
        policy, pre, post = ref.submit(load_policy, ckpt).result()
        frames = sim_frames(args.image_size, policy.config.n_obs_frames)
        payload = body(frames[:1])
        worker = PolicyWorker(policy, pre, post, tmp)  # the in-process reference on the same observation
        obs = worker.decode(decode_body(payload, HEADERS["Content-Type"]))
        single_frame = {k: (v[None] if isinstance(v, torch.Tensor) else [v]) for k, v in obs.items()}
        batch = ref.submit(lambda: pre(worker.scaled_frames(single_frame))).result()

        def timed_call() -> float:
            t = time.perf_counter()
            policy.predict_action_chunk(batch)
            return time.perf_counter() - t

        for _ in range(3):  # warm-up
            ref.submit(timed_call).result()

        def in_process() -> float:
            return ref.submit(timed_call).result()

        variants = {
            "jpeg": ("neon", StdlibClient, payload),
            "raw": ("neon", StdlibClient, body(frames[:1], "raw")),
            "jpeg_noise": ("neon", StdlibClient, body(noise_frames(args.image_size, 1))),
            "jpeg_httpx": ("neon", HttpxClient, payload),
            "floor": ("floor", StdlibClient, payload),
        }
        single, reference = overhead(ckpt, variants, args.rounds, args.overhead_requests, in_process)
        windows = robot_windows(frames, args.clients, ROBOT_WINDOWS)
        phases = {
            "unbatched": load(ckpt, windows, args.seconds, max_batch=1),
            "batched": load(ckpt, windows, args.seconds, max_batch=args.clients),
        }

    report = {
        "backbone": args.backbone,
        "image_px": args.image_size,
        "in_process_predict_ms_p50": ms(reference, 0.5),
        **{f"{name}_{k}": v for name, r in single.items() for k, v in r.items()},
        "clients": args.clients,
        **{f"{phase}_{k}": v for phase, r in phases.items() for k, v in r.items()},
        "batching_throughput_ratio": round(
            phases["batched"]["throughput_rps"] / max(1e-9, phases["unbatched"]["throughput_rps"]), 2
        ),
    }
    print(f"in-process predict_action_chunk p50 {report['in_process_predict_ms_p50']} ms")
    n = args.rounds * args.overhead_requests
    for name, r in single.items():
        client = "httpx" if name.endswith("_httpx") else "http.client"
        inside = "; inside the server (Server-Timing p50): " + ", ".join(
            f"{p} {r[f'overhead_{p}_ms_p50']}" for p in PARTS if f"overhead_{p}_ms_p50" in r
        )
        print(
            f"{name:10} ({r['payload_kb']} kB body, {client}, {n} requests): round trip p50 "
            f"{r['round_trip_ms_p50']} ms (model {r['server_model_ms_p50']}), server overhead p50 {r['server_overhead_ms_p50']} ms "
            f"(p99 {r['server_overhead_ms_p99']}; round p50s {r['server_overhead_ms_round_p50_min']}-"
            f"{r['server_overhead_ms_round_p50_max']})"
            + (inside + " ms" if name != "floor" else ": bare aiohttp + model thread, this machine's floor")
        )
    for phase, r in phases.items():
        print(
            f"{phase:9} {args.clients} clients x {r['seconds']} s (4-frame windows, one new frame each, httpx): {r['requests']} "
            f"requests, {r['errors']} errors, p50 {r['latency_ms_p50']} ms, p99 {r['latency_ms_p99']} ms, "
            f"{r['throughput_rps']} req/s, mean batch {r['mean_batch']}"
        )
    print(json.dumps(report))


if __name__ == "__main__":
    main()
