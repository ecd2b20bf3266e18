"""The server side of the wire format (`wire.py`): request frames, vectors and observations
decoded into the policy's tensors, validated; every violation raises `WireError` naming the field."""

from __future__ import annotations

import base64
import binascii
import io
import math

import numpy as np
import torch
from PIL import Image, UnidentifiedImageError
from torchvision.io import ImageReadMode, decode_image

from ..feature_keys import OBS_AUDIO
from .jpeg_header import is_jpeg, jpeg_size
from .wire import ENCODINGS, MAX_SIDE, WireError


def _bytes(field: str, data) -> bytes:
    if isinstance(data, (bytes, bytearray)):
        return bytes(data)
    if isinstance(data, str):
        try:
            return base64.b64decode(data, validate=True)
        except (binascii.Error, ValueError):
            raise WireError(field, "data is not valid base64") from None
    raise WireError(
        field, f"data must be bytes (msgpack) or a base64 string (JSON), got {type(data).__name__}"
    )


def _decode_encoded(field: str, enc: str, data: bytes) -> torch.Tensor:
    """JPEG/PNG bytes -> (3, H, W) uint8, the size limit checked from the header before any pixel is
    decoded. A JPEG (what robots send) has its header read by `jpeg_size`; anything else by PIL
    (format, mode). libjpeg-turbo / libpng through torchvision decode the pixels into a tensor."""
    try:
        if is_jpeg(data):
            size = jpeg_size(data)
            if size is None:
                raise WireError(field, f"data is not a decodable {enc} image (no JPEG frame header)")
            _check_size(field, *size)
        else:
            with Image.open(io.BytesIO(data)) as im:
                _check_size(field, im.width, im.height)
                if im.format not in ("JPEG", "PNG"):
                    raise WireError(field, f"data is a {im.format} image; send jpeg, png or raw frames")
                if im.format == "PNG" and im.mode not in ("RGB", "RGBA", "L", "LA"):  # palette etc.
                    return torch.from_numpy(np.asarray(im.convert("RGB")).copy()).permute(2, 0, 1)
        return decode_image(torch.frombuffer(bytearray(data), dtype=torch.uint8), mode=ImageReadMode.RGB)
    except WireError:
        raise
    except (UnidentifiedImageError, OSError, ValueError, RuntimeError, Image.DecompressionBombError):
        raise WireError(field, f"data is not a decodable {enc} image") from None


def _check_size(field: str, width: int, height: int) -> None:
    if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
        raise WireError(field, f"image is {width}x{height}; at most {MAX_SIDE} per side")


def decode_frame(field: str, frame, size: int) -> torch.Tensor:
    """One frame -> (3, size, size) uint8. Frames stay uint8 (a quarter of the bytes) until the model
    thread stacks the window and scales it, as an in-process caller does. A frame of another size is
    resized here with PIL (antialiased bilinear), not torch: no torch kernel runs on the event loop
    (see `batching.model_thread`), and session windows hold frames of the policy's size only."""
    if not isinstance(frame, dict):
        raise WireError(
            field, f"a frame must be an object with 'encoding' and 'data', got {type(frame).__name__}"
        )
    enc = frame.get("encoding")
    if enc not in ENCODINGS:
        raise WireError(field, f"encoding={enc!r}; expected one of {list(ENCODINGS)}")
    data = _bytes(field, frame.get("data"))
    if enc == "raw":
        shape = frame.get("shape")
        if (
            not isinstance(shape, list)
            or len(shape) != 3
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in shape)
            or shape[2] != 3
            or not (0 < shape[0] <= MAX_SIDE and 0 < shape[1] <= MAX_SIDE)
        ):
            raise WireError(
                field, f"raw frames need shape [H, W, 3] with 0 < H, W <= {MAX_SIDE}, got {shape!r}"
            )
        if len(data) != shape[0] * shape[1] * 3:
            raise WireError(
                field, f"raw data has {len(data)} bytes, shape {shape} needs {shape[0] * shape[1] * 3}"
            )
        pixels = np.frombuffer(data, dtype=np.uint8).reshape(shape)
        t = torch.from_numpy(pixels.transpose(2, 0, 1).copy())  # one pass: (H, W, 3) -> (3, H, W)
    else:
        t = _decode_encoded(field, enc, data)
    if t.shape[-2:] != (size, size):
        image = Image.fromarray(t.permute(1, 2, 0).numpy()).resize((size, size), Image.Resampling.BILINEAR)
        t = torch.from_numpy(np.asarray(image).transpose(2, 0, 1).copy())
    return t


def decode_vector(field: str, values, width: int | None) -> torch.Tensor:
    if isinstance(values, (bytes, bytearray, str)) or not isinstance(values, list):
        raise WireError(field, f"must be a list of numbers, got {type(values).__name__}")
    if width is not None and len(values) != width:
        raise WireError(field, f"has {len(values)} values, expected {width}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise WireError(field, "must contain only numbers")
    if not all(math.isfinite(v) for v in values):
        raise WireError(field, "contains NaN or infinity")
    return torch.tensor(values, dtype=torch.float32)


def decode_observation(
    doc: dict, cameras: list[str], state_dim: int, image_size: int, max_frames: int
) -> dict:
    """A request document -> the policy's observation dict (unbatched), validated. A camera holds one
    (3, H, W) uint8 frame or a window: the list of its frames, oldest first (stacked on the model thread)."""
    obs = doc.get("observation")
    if not isinstance(obs, dict):
        raise WireError("observation", "missing or not an object")
    task = doc.get("task")
    if not isinstance(task, str) or not task.strip() or len(task) > 1000:
        raise WireError("task", "must be a non-empty instruction string (at most 1000 characters)")
    out: dict = {"task": task}
    for cam in cameras:
        if cam not in obs:
            raise WireError(
                f"observation.{cam}" if not cam.startswith("observation") else cam, "missing camera"
            )
        value = obs[cam]
        frames = value if isinstance(value, list) else [value]
        if not 1 <= len(frames) <= max_frames:
            raise WireError(
                cam, f"send one frame or a window of at most {max_frames} frames, got {len(frames)}"
            )
        decoded = [decode_frame(cam, f, image_size) for f in frames]
        out[cam] = decoded if isinstance(value, list) else decoded[0]  # a window stays a list of frames
    out["observation.state"] = decode_vector("observation.state", obs.get("observation.state"), state_dim)
    if OBS_AUDIO in obs:
        audio = decode_vector(OBS_AUDIO, obs[OBS_AUDIO], None)
        if not 0 < audio.numel() <= 16_000 * 30:
            raise WireError(OBS_AUDIO, "must hold 1 .. 480000 samples (30 s at 16 kHz)")
        out[OBS_AUDIO] = audio
    unknown = sorted(set(obs) - set(cameras) - {"observation.state", OBS_AUDIO})
    if unknown:
        raise WireError(
            unknown[0], f"unknown observation key; this policy takes {cameras + ['observation.state']}"
        )
    return out
