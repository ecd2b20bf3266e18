"""Prometheus series of `neon serve`, with prometheus-client (scraped at GET /metrics).

Per server: requests by path and status, errors (4xx/5xx), the /predict latency histogram and the
model's forwards by batch size (counted by the MicroBatcher, read at scrape time), camera frames
encoded and reused (streaming encoding, read from the policy's frame memo). Safety-layer
interventions are counted in the process's default registry by kind (`g1/safety.py`), so a
robot-side process that runs `NeonClient` + `SafetyLayer` exposes them with
`prometheus_client.start_http_server(port)`, and a server that shares a process with its client
(`neon deploy-sim`) shows them at /metrics beside its own series.
"""

from __future__ import annotations

from prometheus_client import REGISTRY, CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import CounterMetricFamily

LATENCY_BUCKETS_S = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)
CONTENT_TYPE = "text/plain; version=0.0.4"


class _BatchSizes:
    """Exports the MicroBatcher's {batch size: forwards} dict as a counter at scrape time."""

    def __init__(self, sizes: dict[int, int]):
        self.sizes = sizes

    def collect(self):
        family = CounterMetricFamily("neon_model_batches", "Model forwards by batch size", labels=["size"])
        for size, n in sorted(self.sizes.items()):
            family.add_metric([str(size)], n)
        yield family


class _FrameReuse:
    """Exports the policy's frame memo (model/frame_memo.py): camera frames encoded by the backbone,
    and frames whose features were reused from an earlier request (streaming encoding)."""

    def __init__(self, memo):
        self.memo = memo

    def collect(self):
        family = CounterMetricFamily(
            "neon_frames", "Camera frames by how their backbone features were got", labels=["how"]
        )
        family.add_metric(["encoded"], self.memo.encoded)
        family.add_metric(["reused"], self.memo.reused)
        yield family


class ServerMetrics:
    def __init__(self, batch_sizes: dict[int, int], frame_memo=None):
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "neon_requests", "HTTP requests by path and status", ["path", "status"], registry=self.registry
        )
        self.errors = Counter("neon_errors", "Requests answered 4xx or 5xx", registry=self.registry)
        self.latency = Histogram(
            "neon_predict_latency_seconds",
            "Wall time of POST /predict, request read to response",
            buckets=LATENCY_BUCKETS_S,
            registry=self.registry,
        )
        self.registry.register(_BatchSizes(batch_sizes))
        if frame_memo is not None:
            self.registry.register(_FrameReuse(frame_memo))

    def observe(self, path: str, status: int, seconds: float | None) -> None:
        self.requests.labels(path=path, status=str(status)).inc()
        if status >= 400:
            self.errors.inc()
        if seconds is not None:
            self.latency.observe(seconds)

    def exposition(self) -> bytes:
        """This server's series, then the process's (safety interventions, process and GC stats)."""
        return generate_latest(self.registry) + generate_latest(REGISTRY)
