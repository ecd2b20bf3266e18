"""`neon serve`: a Neon checkpoint behind an asyncio HTTP server (aiohttp).

One model worker thread takes requests from a bounded queue (a full queue answers 503 at once);
with `max_batch` > 1 it answers the requests that queued up while it was busy with one batched
forward (`batching.py`). Single frames join their caller's frame window (`sessions.py`). A request
with `"narrate": true` (`"speech": true`) also starts a narration on a thread of its own
(`narration_jobs.py`): the chunk is answered when ready, with a `narration_id` to GET. The event
loop only parses, validates and answers. Loopback by default; a bearer token is required to bind
anywhere else. Malformed requests get a 4xx naming the field; pickle never crosses the wire.
"""

from __future__ import annotations

import asyncio
import base64
import hmac
import time
from concurrent.futures import ThreadPoolExecutor

import torch
from aiohttp import web

from .. import __version__
from ..feature_keys import OBS_AUDIO
from ..g1.embodiment import unit_of
from .access import check_bind
from .batching import MicroBatcher, model_thread
from .live_view import LiveView
from .metrics import CONTENT_TYPE, ServerMetrics
from .narration import wav_bytes
from .narration_jobs import NarrationJobs, NarratorBusy
from .observation_decode import decode_observation, decode_vector
from .sessions import SessionWindows, session_id
from .wire import JSON, MSGPACK, WireError, decode_body, encode_body


class PolicyWorker:
    """The loaded checkpoint; `predict` runs on the worker thread only."""

    def __init__(self, policy, pre, post, checkpoint: str = ""):
        self.policy, self.pre, self.post, self.checkpoint = policy, pre, post, checkpoint
        cfg = policy.config
        self.cameras = list(cfg.cameras)
        self.state_dim = policy.state_dim
        self.names = list(cfg.action_names)
        same = self.state_dim == len(self.names)  # the G1 state lists the commanded joints' positions
        self.state_names = self.names if same else [f"state_{i}" for i in range(self.state_dim)]
        self.image_size = cfg.image_size
        self.narrates, self.speaks = cfg.narrate, cfg.speech
        if self.narrates:  # built here, so the narrator thread never races the model thread to build it
            policy.model._ensure_backbone()

    def health(self) -> dict:
        cfg = self.policy.config
        modalities = ["cameras", "observation.state", "task"] + ([OBS_AUDIO] if cfg.use_audio else [])
        return {
            "status": "ok",
            "version": __version__,
            "model": self.checkpoint,
            "backbone": cfg.backbone,
            "head": cfg.head_type,
            "control_mode": cfg.control_mode,
            "action_names": self.names,
            "action_units": [unit_of(n) for n in self.names],
            "chunk_size": cfg.chunk_size,
            "n_action_steps": cfg.n_action_steps,
            "cameras": self.cameras,
            "n_obs_frames": cfg.n_obs_frames,
            "frame_stride": cfg.frame_stride,
            "fps": cfg.video_fps * cfg.frame_stride,  # the rate of chunk steps and window frames
            "image_size": cfg.image_size,
            "state_dim": self.state_dim,
            "modalities": modalities,
            "supports_rtc": self.policy.supports_rtc(),
            "narrates": self.narrates,
            "speaks": self.speaks,
        }

    def decode(self, doc: dict) -> dict:
        cfg = self.policy.config
        obs = decode_observation(doc, self.cameras, self.state_dim, self.image_size, cfg.n_obs_frames)
        for cam in self.cameras:
            if isinstance(obs[cam], list) and len(obs[cam]) != cfg.n_obs_frames:
                raise WireError(cam, f"a window must hold exactly {cfg.n_obs_frames} frames")
        rtc = doc.get("rtc")
        if rtc is not None and self.policy.config.use_relative_actions:
            raise WireError("rtc", "an RTC prefix needs a policy trained on absolute actions")
        if rtc is not None:
            if not isinstance(rtc, dict):
                raise WireError("rtc", "must be an object with 'prefix' and 'inference_delay'")
            delay = rtc.get("inference_delay")
            if (
                not isinstance(delay, int)
                or isinstance(delay, bool)
                or not 0 <= delay < self.policy.config.chunk_size
            ):
                raise WireError(
                    "rtc.inference_delay", f"must be an integer in [0, {self.policy.config.chunk_size})"
                )
            prefix = rtc.get("prefix")
            if not isinstance(prefix, list) or not 0 < len(prefix) <= self.policy.config.chunk_size:
                raise WireError("rtc.prefix", f"must be a list of 1..{self.policy.config.chunk_size} actions")
            rows = [decode_vector(f"rtc.prefix[{i}]", row, len(self.names)) for i, row in enumerate(prefix)]
            obs["rtc"] = {"prefix": torch.stack(rows), "inference_delay": delay}
        return obs

    def narration_request(self, doc: dict) -> bool | None:
        """None when the request asks for no narration, else whether it asks for speech too."""
        asked = {k: doc.get(k, False) for k in ("narrate", "speech")}
        for key, value in asked.items():
            if not isinstance(value, bool):
                raise WireError(key, f"must be true or false, got {type(value).__name__}")
        if asked["speech"] and not self.speaks:
            raise WireError(
                "speech", "this server does not speak: start it with `neon serve --speech` (Qwen2.5-Omni)"
            )
        if asked["narrate"] and not self.narrates:
            raise WireError(
                "narrate",
                "this server does not narrate: start it with `neon serve --narrate` (VLM backbones)",
            )
        return asked["speech"] if asked["narrate"] or asked["speech"] else None

    @torch.no_grad()
    def narrate(self, obs: dict, speech: bool) -> dict:
        """Runs on the narrator thread; the same preprocessing as `predict`."""
        obs = self.stacked_windows({k: v for k, v in obs.items() if k != "rtc"})
        batch = {k: (v[None] if isinstance(v, torch.Tensor) else [v]) for k, v in obs.items()}
        said = self.policy.narrate(self.pre(self.scaled_frames(batch)), speech=speech)
        out = {"status": "done", "narration": said.text, "narration_ms": round(1e3 * said.seconds, 3)}
        if said.audio is not None:
            out |= {
                "narration_audio": wav_bytes(said.audio, said.sample_rate),
                "sample_rate": said.sample_rate,
            }
        return out

    def reset(self) -> None:
        self.policy.reset()

    @torch.no_grad()
    def predict_batch(self, observations: list[dict]) -> list:
        """Several whole-window observations in one forward (see `batching.batch_signature`);
        one result per observation, a RuntimeError in place of a row that came out non-finite."""
        if len(observations) == 1:
            return [self.predict(observations[0])]
        t0 = time.perf_counter()
        observations = [self.stacked_windows(o) for o in observations]
        batch = {
            k: torch.stack([o[k] for o in observations])
            if isinstance(v, torch.Tensor)
            else [o[k] for o in observations]
            for k, v in observations[0].items()
        }
        actions = self.post(self.policy.predict_action_chunk(self.pre(self.scaled_frames(batch))))
        actions = actions.float().cpu()
        return [self._answer(a, t0, len(observations)) for a in actions]

    @torch.no_grad()
    def predict(self, obs: dict) -> dict:
        t0 = time.perf_counter()
        rtc = obs.pop("rtc", None)
        obs = self.stacked_windows(obs)
        batch = {k: (v[None] if isinstance(v, torch.Tensor) else [v]) for k, v in obs.items()}
        model_in = self.pre(self.scaled_frames(batch))
        kwargs = {}
        if rtc is not None:  # the prefix arrives in physical units; the model works normalised
            kwargs = {
                "prev_chunk_left_over": self._normalise_actions(rtc["prefix"]),
                "inference_delay": rtc["inference_delay"],
            }
        chunk = self.policy.predict_action_chunk(model_in, **kwargs)
        result = self._answer(self.post(chunk)[0].float().cpu(), t0, 1)
        if isinstance(result, Exception):
            raise result
        return result

    def stacked_windows(self, obs: dict) -> dict:
        """Frame windows (lists of (3, H, W) frames) -> (T, 3, H, W) tensors. This runs on the model
        thread: in-process, the policy stacks its own frame window inside `predict_action_chunk`."""
        return {**obs, **{c: torch.stack(obs[c]) for c in self.cameras if isinstance(obs[c], list)}}

    def scaled_frames(self, batch: dict) -> dict:
        """uint8 camera frames -> floats in [0, 1], the policy's input (LeRobot scales the same way)."""
        return {**batch, **{c: batch[c].float().div_(255.0) for c in self.cameras}}

    def _answer(self, actions: torch.Tensor, t0: float, batch_size: int) -> dict | RuntimeError:
        if not torch.isfinite(actions).all():
            return RuntimeError("the policy produced a non-finite action")
        return {
            "actions": actions.tolist(),
            "names": self.names,
            "units": [unit_of(n) for n in self.names],
            "chunk_size": int(actions.shape[0]),
            "inference_ms": round(1e3 * (time.perf_counter() - t0), 3),
            "batch_size": batch_size,
        }

    def _normalise_actions(self, prefix: torch.Tensor) -> torch.Tensor:
        """The prefix (physical units) as the policy's normalised actions, by the saved
        preprocessor's own normaliser step run on an action-only transition."""
        from lerobot.processor import NormalizerProcessorStep, TransitionKey
        from lerobot.processor.converters import create_transition

        step = next((s for s in self.pre.steps if isinstance(s, NormalizerProcessorStep)), None)
        if step is None:
            return prefix
        return step(create_transition(action=prefix))[TransitionKey.ACTION].cpu()


def log_request(
    view: LiveView, worker, t: float, frames: dict, obs: dict, out: dict, latency_s: float
) -> None:
    """One answered request in the live view: frames, the state as measured, the chunk's first
    action as commanded, a chunk mark with its latency (rerun's time is per thread: one thread logs)."""
    view.at(t)
    view.frames(frames)
    view.joints("measured", worker.state_names, obs["observation.state"])
    view.joints("commanded", worker.names, out["actions"][0])
    view.chunk(latency_s)


def route_label(request: web.Request) -> str:
    """The route a request matched ("/narration/{id}", "/{tail}" for unknown paths), not its path:
    one metrics series per endpoint, however many ids or stray paths clients send."""
    resource = request.match_info.route.resource
    return resource.canonical if resource is not None else "unmatched"


def server_timing(seconds: dict[str, float]) -> str:
    """A W3C Server-Timing header value (durations in ms): where a request's time went on the server."""
    return ", ".join(f"{name};dur={1e3 * max(0.0, s):.3f}" for name, s in seconds.items())


def parse_server_timing(header: str) -> dict[str, float]:
    """The inverse of `server_timing`: {name: ms}."""
    parts = (item.split(";dur=") for item in header.split(",") if ";dur=" in item)
    return {name.strip(): float(ms) for name, ms in parts}


def build_app(
    worker: PolicyWorker,
    *,
    token: str | None = None,
    queue_size: int = 8,
    max_body_mb: float = 16,
    max_batch: int = 1,
    executor: ThreadPoolExecutor | None = None,
    view: LiveView | None = None,
) -> web.Application:
    """`executor`: the model thread (`batching.model_thread`) that loaded the worker's policy;
    `view`: a rerun live view of every answered request (serving/live_view.py), logged on a thread
    of its own so neither the event loop nor the model waits for rerun."""
    model = MicroBatcher(worker.predict_batch, max_batch, executor)
    view_thread = ThreadPoolExecutor(1, thread_name_prefix="neon-live-view") if view is not None else None
    cfg = worker.policy.config
    windows = SessionWindows(worker.cameras, cfg.n_obs_frames, cfg.frame_stride)
    net = worker.policy.model
    metrics = ServerMetrics(model.batch_sizes, net.frame_memo if net.streams_frames else None)
    slots = asyncio.Semaphore(queue_size)
    started = time.perf_counter()
    narrations = NarrationJobs(worker.narrate) if worker.narrates else None

    def error(status: int, message: str, field_name: str | None = None) -> web.Response:
        body = {"error": message, **({"field": field_name} if field_name else {})}
        return web.json_response(body, status=status)

    @web.middleware
    async def guard(request: web.Request, handler):
        t0 = time.perf_counter()
        if token and request.path != "/health":
            given = request.headers.get("Authorization", "")
            if not hmac.compare_digest(given.encode(), f"Bearer {token}".encode()):
                resp = error(401, "missing or wrong bearer token (Authorization: Bearer <token>)")
                metrics.observe(route_label(request), resp.status, None)
                return resp
        try:
            resp = await handler(request)
        except WireError as err:
            resp = error(err.status, err.message, err.field)
        except web.HTTPException as err:
            if err.status >= 500:
                raise
            resp = error(err.status, err.reason)
        metrics.observe(
            route_label(request),
            resp.status,
            time.perf_counter() - t0 if request.path == "/predict" else None,
        )
        return resp

    async def health(_: web.Request) -> web.Response:
        return web.json_response(worker.health())

    async def metrics_view(_: web.Request) -> web.Response:
        return web.Response(body=metrics.exposition(), headers={"Content-Type": CONTENT_TYPE})

    async def reset(request: web.Request) -> web.Response:
        body = await request.read()
        if body:  # {"session": id}: forget that caller's frames only
            windows.reset(session_id(decode_body(body, request.headers.get("Content-Type", JSON))))
            return web.json_response({"status": "reset", "sessions": len(windows)})
        windows.reset()
        await model.call(worker.reset)
        return web.json_response({"status": "reset"})

    async def predict(request: web.Request) -> web.Response:
        t0 = time.perf_counter()
        try:
            body = await request.read()
        except web.HTTPRequestEntityTooLarge:
            raise WireError("body", f"larger than the {max_body_mb:g} MB limit", 413) from None
        t_read = time.perf_counter()
        doc = decode_body(body, request.headers.get("Content-Type", JSON))
        obs, session = worker.decode(doc), session_id(doc)
        speech = worker.narration_request(doc)
        if slots.locked():
            return error(503, f"busy: {queue_size} requests already queued")
        obs = windows.complete(session, obs)  # a single frame joins its caller's window
        t_decoded = time.perf_counter()
        narration = {}
        if speech is not None:  # started before the chunk, answered after it
            try:
                narration = {"narration_id": narrations.submit(dict(obs), speech)}
            except NarratorBusy as err:
                narration = {"narration_error": str(err)}
        async with slots:
            out = await model.submit(obs)
        out = {**out, **narration}
        t_answered = time.perf_counter()
        data, ctype = encode_body(
            out, request.headers.get("Accept") or request.headers.get("Content-Type", JSON)
        )
        timing = {
            "read": t_read - t0,
            "decode": t_decoded - t_read,
            "queue": t_answered - t_decoded - out["inference_ms"] / 1e3,  # waiting + thread hand-offs
            "model": out["inference_ms"] / 1e3,
            "encode": time.perf_counter() - t_answered,
        }
        if view_thread is not None:
            frames = {c: obs[c] for c in worker.cameras}
            latency = time.perf_counter() - t0
            view_thread.submit(log_request, view, worker, t0 - started, frames, obs, out, latency)
        return web.Response(body=data, content_type=ctype, headers={"Server-Timing": server_timing(timing)})

    async def narration(request: web.Request) -> web.Response:
        """GET /narration/<id>?wait=<s>: 200 with the narration, 202 while it is being made."""
        if narrations is None:
            raise WireError(
                "narrate", "this server does not narrate: start it with `neon serve --narrate`", 404
            )
        job = request.match_info["id"]
        try:
            wait_s = min(60.0, max(0.0, float(request.query.get("wait", 0))))
        except ValueError:
            raise WireError("wait", "must be a number of seconds") from None
        try:
            done = await narrations.result(job, wait_s)
        except KeyError:
            raise WireError(
                "id", f"no narration {job!r} (unknown, or forgotten: the last 32 are kept)", 404
            ) from None
        except Exception as err:  # the narration itself failed: say why, the server goes on
            return error(500, f"narration failed: {type(err).__name__}: {err}")
        if done is None:
            return web.json_response({"status": "pending"}, status=202)
        accept = request.headers.get("Accept", JSON)
        if "narration_audio" in done and not accept.startswith(MSGPACK):  # JSON carries bytes as base64
            done = {**done, "narration_audio": base64.b64encode(done["narration_audio"]).decode()}
        data, ctype = encode_body(done, accept)
        return web.Response(body=data, content_type=ctype)

    async def not_found(_: web.Request) -> web.Response:
        raise WireError(
            "path",
            "unknown endpoint; use GET /health, GET /metrics, POST /predict, POST /reset, GET /narration/<id>",
            404,
        )

    app = web.Application(middlewares=[guard], client_max_size=int(max_body_mb * 2**20))
    app.router.add_get("/health", health)
    app.router.add_get("/metrics", metrics_view)
    app.router.add_post("/reset", reset)
    app.router.add_post("/predict", predict)
    app.router.add_get("/narration/{id}", narration)
    app.router.add_route("*", "/{tail:.*}", not_found)

    async def stop_worker(_: web.Application) -> None:
        model.shutdown()
        if narrations is not None:
            narrations.shutdown()
        if view_thread is not None:
            view_thread.shutdown(wait=True)  # every answered request is logged before the view closes

    app.on_cleanup.append(stop_worker)
    return app


def serve(
    policy_path: str,
    host: str = "127.0.0.1",
    port: int = 8300,
    token: str | None = None,
    device: str = "cpu",
    queue_size: int = 8,
    max_body_mb: float = 16,
    max_batch: int = 1,
    display: str | None = None,
    narrate: bool = False,
    speech: bool = False,
) -> None:
    """`display`: "" opens a rerun viewer, "<file>.rrd" records to a file (serving/live_view.py);
    `narrate` / `speech`: load the policy so that it can narrate (VLM families) / speak (Omni)."""
    check_bind(host, token)
    from ..evaluation.checkpoint import load_policy

    executor = model_thread()  # loads the policy and then runs it (see model_thread)
    extra = {k: True for k, on in (("narrate", narrate), ("speech", speech)) if on}
    policy, pre, post = executor.submit(load_policy, policy_path, device, **extra).result()
    app = build_app(
        PolicyWorker(policy, pre, post, str(policy_path)),
        token=token,
        queue_size=queue_size,
        max_body_mb=max_body_mb,
        max_batch=max_batch,
        executor=executor,
        view=LiveView(display, "neon_serve") if display is not None else None,
    )
    print(f"neon serve: {policy_path} on http://{host}:{port}", flush=True)
    web.run_app(app, host=host, port=port, print=None, access_log=None)
