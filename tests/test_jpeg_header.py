"""`jpeg_size` reads the size PIL reads, from every kind of JPEG a camera or encoder writes, and
returns None (never raises) on anything malformed."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from lerobot_policy_neon.serving.jpeg_header import jpeg_size


def jpeg(width: int, height: int, **save) -> bytes:
    pixels = np.random.default_rng(width).integers(0, 255, (height, width, 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(pixels).convert(save.pop("mode", "RGB")).save(buf, format="JPEG", **save)
    return buf.getvalue()


@pytest.mark.parametrize(
    "data",
    [
        jpeg(224, 224),
        jpeg(640, 480, progressive=True),
        jpeg(31, 17, mode="L"),
        jpeg(300, 200, mode="CMYK"),
        jpeg(128, 96, exif=Image.Exif().tobytes(), comment=b"camera 3", dpi=(72, 72)),
        jpeg(64, 48, quality=20, subsampling=2, optimize=True),
    ],
    ids=["baseline", "progressive", "grayscale", "cmyk", "exif_comment", "optimised"],
)
def test_size_matches_pil(data):
    with Image.open(io.BytesIO(data)) as im:
        assert jpeg_size(data) == im.size


def test_truncated_or_foreign_data_gives_none():
    data = jpeg(224, 224)
    sof = data.index(b"\xff\xc0")
    for cut in range(sof + 9):  # every prefix that ends before the frame header's size fields
        assert jpeg_size(data[:cut]) is None
    assert jpeg_size(b"\x89PNG\r\n\x1a\n" + data[8:]) is None
    assert jpeg_size(data[:2] + b"\xff\xda\x00\x08" + data[6:]) is None  # scan data before any frame header
    assert jpeg_size(data[:4] + b"\x00\x01" + data[6:]) is None  # a segment length below its own 2 bytes
