"""Cut one episode out of a (possibly shared) video file and encode it on its own."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

from ..data.layout import EpisodeVideo, decode_span


def write_episode_video(
    video: EpisodeVideo, fps: float, dst: Path, vcodec: str = "h264", crf: int = 18
) -> int:
    """Re-encode the episode's frames to `dst` (yuv420p, one keyframe every 2 s); returns the count."""
    import av

    codec = {"h264": "libx264", "av1": "libsvtav1"}.get(vcodec, vcodec)
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_suffix(".partial.mp4")
    count = 0
    rate = Fraction(fps).limit_denominator(1001)
    with av.open(str(tmp), mode="w") as out:
        stream = None
        for frame_rgb in decode_span(video, fps):
            if stream is None:
                stream = out.add_stream(codec, rate=rate, options={"crf": str(crf), "g": str(int(2 * fps))})
                stream.height, stream.width = frame_rgb.shape[:2]
                stream.pix_fmt = "yuv420p"
                stream.time_base = 1 / rate
            frame = av.VideoFrame.from_ndarray(frame_rgb, format="rgb24").reformat(format="yuv420p")
            frame.pts = count
            out.mux(stream.encode(frame))
            count += 1
        if stream is not None:
            out.mux(stream.encode())
    tmp.rename(dst)
    return count
