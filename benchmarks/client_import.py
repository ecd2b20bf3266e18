"""What the robot side costs to import: `NeonClient` + the safety layer + the wire format, against
importing the policy itself (what the client pulled in before 0.3), each in a fresh interpreter.

    python benchmarks/client_import.py [--runs 3]

Median wall time of the imports, peak RSS of the process and modules loaded, over `--runs` fresh
processes each. The last line is one JSON object with the headline figures.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

IMPORTS = {
    "robot_side": "from lerobot_policy_neon.serving.client import NeonClient\n"
    "from lerobot_policy_neon.g1.safety import SafetyLayer\n"
    "from lerobot_policy_neon.serving.wire import encode_frame\n",
    "policy": "from lerobot_policy_neon.modeling_neon import NeonPolicy\n",
}
PROBE = (
    "import resource, sys, time\n"
    "t = time.perf_counter()\n"
    "{imports}"
    "s = time.perf_counter() - t\n"
    "heavy = sorted(m for m in ('torch', 'lerobot', 'transformers') if m in sys.modules)\n"
    "print(s, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024, len(sys.modules), ','.join(heavy))\n"
)


def measure(imports: str, runs: int) -> dict:
    rows = []
    for _ in range(runs):
        out = subprocess.run(
            [sys.executable, "-c", PROBE.format(imports=imports)], capture_output=True, text=True, check=True
        ).stdout.split()
        rows.append((float(out[0]), int(out[1]), int(out[2]), out[3] if len(out) > 3 else ""))
    return {
        "import_s_p50": round(statistics.median(r[0] for r in rows), 3),
        "rss_MiB_p50": statistics.median(r[1] for r in rows),
        "modules": rows[-1][2],
        "heavy_modules": rows[-1][3] or "none",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    results = {name: measure(code, args.runs) for name, code in IMPORTS.items()}
    print(f"{'import':<12}{'seconds':>9}{'RSS MiB':>9}{'modules':>9}  heavy modules loaded")
    for name, r in results.items():
        print(f"{name:<12}{r['import_s_p50']:>9}{r['rss_MiB_p50']:>9}{r['modules']:>9}  {r['heavy_modules']}")
    client, policy = results["robot_side"], results["policy"]
    print(
        json.dumps(
            {
                "client_import_s_p50": client["import_s_p50"],
                "client_rss_MiB": client["rss_MiB_p50"],
                "policy_import_s_p50": policy["import_s_p50"],
                "policy_rss_MiB": policy["rss_MiB_p50"],
                "import_speedup": round(policy["import_s_p50"] / client["import_s_p50"], 1),
            }
        )
    )


if __name__ == "__main__":
    main()
