"""`meta/provenance.jsonl`: how each episode of a generated dataset was made (task, seed, slots,
variation, source), one JSON object per episode, written by `synth/generate.py`."""

from __future__ import annotations

import json
from pathlib import Path


def read_provenance(root: str | Path) -> list[dict]:
    path = Path(root) / "meta" / "provenance.jsonl"
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
