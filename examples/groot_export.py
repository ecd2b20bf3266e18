"""Hand a Neon sim dataset to GR00T, check it, and read it back.

    python examples/groot_export.py --dataset.root outputs/example_sim/data --out outputs/example_groot

Writes GR00T-flavoured LeRobot v2.1 (per-episode parquet + mp4, meta/modality.json from the G1
embodiment table, stats.json with q01/q99), runs the same checks `neon data check` does, and imports
it back to LeRobot v3 to show the round trip keeps every state/action value.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from lerobot_policy_neon.data.checks import check_dataset
from lerobot_policy_neon.data.layout import DatasetLayout
from lerobot_policy_neon.groot.export import export_groot
from lerobot_policy_neon.groot.importer import import_groot


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dataset.root", dest="root", required=True, help="a LeRobot v3 dataset")
    ap.add_argument("--out", default="outputs/example_groot")
    args = ap.parse_args()
    out = Path(args.out)
    exported = export_groot(args.root, out / "groot_v21")
    print("modality.json action groups:", json.dumps(exported["modality"]["action"]))
    report = check_dataset(out / "groot_v21")
    print(f"neon data check: {report['errors']} errors, {report['warnings']} warnings")
    import_groot(out / "groot_v21", out / "back_v3")
    a, b = DatasetLayout(args.root), DatasetLayout(out / "back_v3")
    same = all(
        np.array_equal(np.stack(a.episode_rows(e)[k].to_numpy()), np.stack(b.episode_rows(e)[k].to_numpy()))
        for e in a.episode_indices()
        for k in ("observation.state", "action")
    )
    print(f"round trip v3 -> GR00T v2.1 -> v3 keeps every state/action value: {same}")


if __name__ == "__main__":
    main()
