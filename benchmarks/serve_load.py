"""Load on `neon serve` over loopback: concurrent clients, latency, throughput, server overhead.

    python benchmarks/serve_load.py [--clients 8] [--seconds 60] [--backbone torchvision:mobilenet_v2]

Serves the CPU preset's architecture (random decoder: speed does not depend on training) at 224 px
and sends one 224x224 ego-camera frame rendered by our sim + state per request (msgpack). First a
single client measures the server's own overhead per request (round trip minus the model time the
server reports for that request: pre-processing, policy, post-processing) with the frame as JPEG,
as raw uint8 pixels, and as a JPEG of uniform noise (JPEG's worst case); the in-process
`predict_action_chunk` latency on the same observation is measured in the same run for reference.
Then N clients hammer the server for the given time, each sending the whole 4-frame JPEG window of
sim frames as `NeonClient` does: once with micro-batching off (`max_batch=1`) and once with it on
(`max_batch=N`), same payload.
Last line: JSON with the headline figures.
"""

from __future__ import annotations

import argparse
import io
import json
import re
import statistics
import tempfile
import threading
import time

import httpx
import msgpack
import numpy as np
import torch
from PIL import Image

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.server import PolicyWorker, build_app, parse_server_timing

CAM = "observation.images.ego_view"
HEADERS = {"Content-Type": "application/msgpack", "Accept": "application/msgpack"}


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


def body(frames: list[np.ndarray], encoding: str = "jpeg") -> bytes:
    """One frame (the server's frame window advances) or, given several, the whole window;
    JPEG (quality 90) or raw uint8 pixels."""
    encoded = []
    for pixels in frames:
        if encoding == "raw":
            encoded.append({"encoding": "raw", "data": pixels.tobytes(), "shape": list(pixels.shape)})
            continue
        buf = io.BytesIO()
        Image.fromarray(pixels).save(buf, format="JPEG", quality=90)
        encoded.append({"encoding": "jpeg", "data": buf.getvalue()})
    cam = encoded[0] if len(frames) == 1 else encoded
    doc = {"task": "push the block to the goal", "observation": {CAM: cam, "observation.state": [0.0] * 17}}
    return msgpack.packb(doc, use_bin_type=True)


def load(worker: PolicyWorker, payload: bytes, clients: int, seconds: float, max_batch: int) -> dict:
    """`clients` threads post `payload` back to back for `seconds`; latencies, errors, throughput."""
    latencies, errors, lock = [], [], threading.Lock()
    with ServerThread(build_app(worker, queue_size=max(8, clients), max_batch=max_batch)) as server:
        url = f"{server.url}/predict"
        stop_at = time.perf_counter() + seconds

        def hammer():
            with httpx.Client(headers=HEADERS, timeout=60) as c:
                while time.perf_counter() < stop_at:
                    t = time.perf_counter()
                    try:
                        ok = c.post(url, content=payload).status_code == 200
                    except httpx.HTTPError:
                        ok = False
                    with lock:
                        (latencies if ok else errors).append(time.perf_counter() - t)

        threads = [threading.Thread(target=hammer) for _ in range(clients)]
        t0 = time.perf_counter()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        wall = time.perf_counter() - t0
        batches = model_batches(httpx.get(f"{server.url}/metrics").text)
    ms = lambda xs, q: round(1e3 * float(np.quantile(xs, q)), 2) if xs else None  # noqa: E731
    return {
        "seconds": round(wall, 1),
        "requests": len(latencies),
        "errors": len(errors),
        "latency_ms_p50": ms(latencies, 0.5),
        "latency_ms_p99": ms(latencies, 0.99),
        "throughput_rps": round(len(latencies) / wall, 2),
        "mean_batch": round(sum(k * n for k, n in batches.items()) / max(1, sum(batches.values())), 2),
    }


def single_client(worker: PolicyWorker, payload: bytes, requests: int) -> dict:
    """One client, back to back: round trip, overhead (round trip minus the model time the server
    reports) and the server's own Server-Timing parts, p50 in ms (overhead p99 too)."""
    overhead, round_trip, parts = [], [], []
    with ServerThread(build_app(worker)) as server, httpx.Client(headers=HEADERS, timeout=60) as c:
        url = f"{server.url}/predict"
        for _ in range(requests):
            t = time.perf_counter()
            r = c.post(url, content=payload).raise_for_status()
            rt = time.perf_counter() - t
            round_trip.append(rt)
            overhead.append(rt - msgpack.unpackb(r.content)["inference_ms"] / 1e3)
            parts.append(parse_server_timing(r.headers["Server-Timing"]))
    ms = lambda xs, q: round(1e3 * float(np.quantile(xs, q)), 2)  # noqa: E731
    return {
        "payload_kb": round(len(payload) / 1024, 1),
        "round_trip_ms_p50": ms(round_trip, 0.5),
        "server_overhead_ms_p50": ms(overhead, 0.5),
        "server_overhead_ms_p99": ms(overhead, 0.99),
        **{
            f"overhead_{name}_ms_p50": round(statistics.median(p[name] for p in parts), 3)
            for name in ("read", "decode", "queue", "encode")
        },
    }


def model_batches(prometheus: str) -> dict[int, int]:
    """{batch size: forwards} from the server's neon_model_batches_total counters."""
    found = re.findall(r'neon_model_batches_total\{size="(\d+)"\} (\d+)', prometheus)
    return {int(k): int(n) for k, n in found}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--overhead-requests", type=int, default=50)
    ap.add_argument("--backbone", default="torchvision:mobilenet_v2")
    ap.add_argument("--image-size", type=int, default=224)
    args = ap.parse_args()
    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as tmp:
        policy, pre, post = load_policy(checkpoint(args.backbone, args.image_size, tmp))
        frames = sim_frames(args.image_size, policy.config.n_obs_frames)
        payload = body(frames[:1])
        # in-process reference on the same observation
        from lerobot_policy_neon.serving.wire import decode_body

        worker = PolicyWorker(policy, pre, post, tmp)
        obs = worker.decode(decode_body(payload, HEADERS["Content-Type"]))
        in_process = []
        for _ in range(args.overhead_requests):
            batch = pre({k: (v[None] if isinstance(v, torch.Tensor) else [v]) for k, v in obs.items()})
            t = time.perf_counter()
            policy.predict_action_chunk(batch)
            in_process.append(time.perf_counter() - t)

        payloads = {
            "jpeg": payload,
            "raw": body(frames[:1], "raw"),
            "jpeg_noise": body(noise_frames(args.image_size, 1)),
        }
        single = {name: single_client(worker, p, args.overhead_requests) for name, p in payloads.items()}

        window = body(frames)
        phases = {
            "unbatched": load(worker, window, args.clients, args.seconds, max_batch=1),
            "batched": load(worker, window, args.clients, args.seconds, max_batch=args.clients),
        }

    ms = lambda xs, q: round(1e3 * float(np.quantile(xs, q)), 2)  # noqa: E731
    report = {
        "backbone": args.backbone,
        "image_px": args.image_size,
        "in_process_predict_ms_p50": ms(in_process, 0.5),
        **{f"{enc}_{k}": v for enc, r in single.items() for k, v in r.items()},
        "clients": args.clients,
        **{f"{phase}_{k}": v for phase, r in phases.items() for k, v in r.items()},
        "batching_throughput_ratio": round(
            phases["batched"]["throughput_rps"] / max(1e-9, phases["unbatched"]["throughput_rps"]), 2
        ),
    }
    print(f"in-process predict_action_chunk p50 {report['in_process_predict_ms_p50']} ms")
    for enc, r in single.items():
        print(
            f"one {enc} frame ({r['payload_kb']} kB body): round trip p50 {r['round_trip_ms_p50']} ms, server overhead "
            f"p50 {r['server_overhead_ms_p50']} ms (p99 {r['server_overhead_ms_p99']}); inside the server "
            "(Server-Timing, p50): "
            + ", ".join(f"{n} {r[f'overhead_{n}_ms_p50']} ms" for n in ("read", "decode", "queue", "encode"))
            + "; the rest is the HTTP client, loopback TCP and aiohttp's request parsing"
        )
    for phase, r in phases.items():
        print(
            f"{phase:9} {args.clients} clients x {r['seconds']} s (4-frame windows): {r['requests']} requests, "
            f"{r['errors']} errors, p50 {r['latency_ms_p50']} ms, p99 {r['latency_ms_p99']} ms, "
            f"{r['throughput_rps']} req/s, mean batch {r['mean_batch']}"
        )
    print(json.dumps(report))


if __name__ == "__main__":
    main()
