"""The /predict wire format: JSON or msgpack bodies, never pickle.

Request::

    {"observation": {
        "observation.images.<cam>": FRAME or [FRAME, ...]   # one frame, or the window oldest first
        "observation.state": [float, ...],                  # the control mode's state, physical units
        "observation.audio": [float, ...]                   # optional, 16 kHz mono window
     },
     "task": "pick up the red box",
     "session": "robot-7"}                                  # optional: whose window a single frame joins

    FRAME = {"encoding": "jpeg" | "png", "data": <bytes>}                      (msgpack: raw bytes)
          | {"encoding": "raw", "data": <bytes>, "shape": [H, W, 3]}          (JSON: base64 string)

Response: {"actions": [[...] x action_dim] x chunk_size, "names": [...], "units": [...], ...}.
Every violation raises `WireError` naming the field and what was expected.

This module is the format both sides share and imports neither torch nor LeRobot (the robot side
runs it); the server's decoding into tensors is `observation_decode.py`.
"""

from __future__ import annotations

import io
import json

import msgpack
import numpy as np
from PIL import Image

JSON, MSGPACK = "application/json", "application/msgpack"
MAX_SIDE = 4096
ENCODINGS = ("jpeg", "png", "raw")


class WireError(ValueError):
    def __init__(self, field: str, message: str, status: int = 422):
        super().__init__(f"{field}: {message}")
        self.field, self.message, self.status = field, message, status


def decode_body(body: bytes, content_type: str) -> dict:
    ctype = (content_type or "").split(";")[0].strip().lower()
    try:
        if ctype == MSGPACK:
            doc = msgpack.unpackb(body, raw=False, strict_map_key=True)
        elif ctype in (JSON, ""):
            doc = json.loads(body)
        else:
            raise WireError("Content-Type", f"{ctype!r} is not supported; send {JSON} or {MSGPACK}", 415)
    except WireError:
        raise
    except Exception as err:  # any parse failure of an untrusted body is the client's error
        raise WireError("body", f"not valid {ctype or JSON}: {type(err).__name__}", 400) from None
    if not isinstance(doc, dict):
        raise WireError("body", f"must be an object, got {type(doc).__name__}", 400)
    return doc


def encode_body(doc: dict, content_type: str) -> tuple[bytes, str]:
    if (content_type or "").split(";")[0].strip().lower() == MSGPACK:
        return msgpack.packb(doc, use_bin_type=True), MSGPACK
    return json.dumps(doc).encode(), JSON


def encode_frame(frame: np.ndarray, encoding: str = "jpeg", quality: int = 90) -> dict:
    """An HxWx3 uint8 frame as a FRAME document (what `NeonClient` sends)."""
    if encoding == "raw":
        pixels = np.ascontiguousarray(frame, dtype=np.uint8)
        return {"encoding": "raw", "data": pixels.tobytes(), "shape": list(pixels.shape)}
    if encoding not in ("jpeg", "png"):
        raise ValueError(f"encoding={encoding!r}; expected one of {list(ENCODINGS)}")
    buf = io.BytesIO()
    if encoding == "jpeg":
        Image.fromarray(frame).save(buf, format="JPEG", quality=quality)
    else:
        Image.fromarray(frame).save(buf, format="PNG")
    return {"encoding": encoding, "data": buf.getvalue()}
