"""Load on `neon serve` over loopback: concurrent clients, latency, throughput, server overhead.

    python benchmarks/serve_load.py [--clients 8] [--seconds 60] [--backbone torchvision:mobilenet_v2]

Serves the CPU preset's architecture (random decoder: speed does not depend on training) at 224 px
and sends one 224x224 JPEG frame + state per request (msgpack). First a single client measures the
server's own overhead per request: round trip minus the model time the server reports for that
request (pre-processing, policy, post-processing); the in-process `predict_action_chunk` latency
on the same observation is measured in the same run for reference. Then N clients hammer the
server for the given time. Last line: JSON with the headline figures.
"""

from __future__ import annotations

import argparse
import io
import json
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
from lerobot_policy_neon.serving.server import PolicyWorker, build_app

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


def body(image: int) -> bytes:
    img = np.random.default_rng(0).integers(0, 255, (image, image, 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="JPEG", quality=90)
    doc = {
        "task": "pick up the red box",
        "observation": {CAM: {"encoding": "jpeg", "data": buf.getvalue()}, "observation.state": [0.0] * 17},
    }
    return msgpack.packb(doc, use_bin_type=True)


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
        payload = body(args.image_size)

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

        with ServerThread(build_app(worker, queue_size=max(8, args.clients))) as server:
            url = f"{server.url}/predict"
            overhead, round_trip = [], []
            with httpx.Client(headers=HEADERS, timeout=60) as c:
                for _ in range(args.overhead_requests):
                    t = time.perf_counter()
                    r = c.post(url, content=payload).raise_for_status()
                    rt = time.perf_counter() - t
                    round_trip.append(rt)
                    overhead.append(rt - msgpack.unpackb(r.content)["inference_ms"] / 1e3)

            latencies, errors, lock = [], [], threading.Lock()
            stop_at = time.perf_counter() + args.seconds

            def hammer():
                with httpx.Client(headers=HEADERS, timeout=60) as c:
                    while time.perf_counter() < stop_at:
                        t = time.perf_counter()
                        try:
                            r = c.post(url, content=payload)
                            ok = r.status_code == 200
                        except httpx.HTTPError:
                            ok = False
                        with lock:
                            (latencies if ok else errors).append(time.perf_counter() - t)

            threads = [threading.Thread(target=hammer) for _ in range(args.clients)]
            t0 = time.perf_counter()
            for th in threads:
                th.start()
            for th in threads:
                th.join()
            wall = time.perf_counter() - t0

    ms = lambda xs, q: round(1e3 * float(np.quantile(xs, q)), 2)  # noqa: E731
    report = {
        "backbone": args.backbone,
        "image_px": args.image_size,
        "in_process_predict_ms_p50": ms(in_process, 0.5),
        "single_client_round_trip_ms_p50": ms(round_trip, 0.5),
        "server_overhead_ms_p50": ms(overhead, 0.5),
        "server_overhead_ms_p99": ms(overhead, 0.99),
        "clients": args.clients,
        "seconds": round(wall, 1),
        "requests": len(latencies),
        "errors": len(errors),
        "latency_ms_p50": ms(latencies, 0.5) if latencies else None,
        "latency_ms_p99": ms(latencies, 0.99) if latencies else None,
        "throughput_rps": round(len(latencies) / wall, 2),
    }
    print(
        f"in-process predict_action_chunk p50 {report['in_process_predict_ms_p50']} ms; single-client round trip "
        f"p50 {report['single_client_round_trip_ms_p50']} ms; server overhead p50 {report['server_overhead_ms_p50']} ms"
    )
    print(
        f"{args.clients} clients x {report['seconds']} s: {report['requests']} requests, {report['errors']} errors, "
        f"p50 {report['latency_ms_p50']} ms, p99 {report['latency_ms_p99']} ms, {report['throughput_rps']} req/s"
    )
    print(json.dumps(report))


if __name__ == "__main__":
    main()
