"""Narration on the wire: WAV bytes and the reply `NeonClient.narration` returns.
Imports neither torch nor LeRobot (the robot side runs it)."""

from __future__ import annotations

import io
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def wav_bytes(samples: np.ndarray, sample_rate: int) -> bytes:
    """Mono float samples in [-1, 1] -> a 16-bit PCM WAV file."""
    pcm = (np.clip(np.asarray(samples, dtype=np.float32).reshape(-1), -1, 1) * 32767).astype("<i2")
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(sample_rate))
        w.writeframes(pcm.tobytes())
    return buf.getvalue()


def wav_samples(data: bytes) -> tuple[np.ndarray, int]:
    """A 16-bit mono WAV file -> (float32 samples in [-1, 1], sample rate)."""
    with wave.open(io.BytesIO(data), "rb") as w:
        if w.getsampwidth() != 2 or w.getnchannels() != 1:
            raise ValueError(f"expected 16-bit mono WAV, got {8 * w.getsampwidth()}-bit x {w.getnchannels()}")
        pcm = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")
        return pcm.astype(np.float32) / 32767, w.getframerate()


@dataclass
class NarrationReply:
    """What the server said the robot is about to do; `audio` is WAV bytes when speech was asked."""

    text: str
    narration_ms: float
    audio: bytes | None = None
    sample_rate: int | None = None

    def save(self, path: str | Path) -> Path:
        if self.audio is None:
            raise ValueError("this narration has no audio: ask for it with speech=True")
        path = Path(path)
        path.write_bytes(self.audio)
        return path

    def play(self) -> None:
        """Play the speech on the default output device (needs the optional `sounddevice`)."""
        if self.audio is None:
            raise ValueError("this narration has no audio: ask for it with speech=True")
        try:
            import sounddevice
        except ImportError:
            raise ImportError(
                "playing speech needs sounddevice: pip install sounddevice (or .save() it)"
            ) from None
        samples, rate = wav_samples(self.audio)
        sounddevice.play(samples, rate, blocking=True)
