"""The `neon` command: what Neon adds to LeRobot's own CLIs."""

from __future__ import annotations

import argparse
import json
import os
import sys

from .sim.suites import LANGUAGE_AXES, SUITES
from .synth import cli as synth_cli

# Sub-commands whose remaining arguments go to a LeRobot parser (which checks them itself).
FORWARDS_REST = ("policy-server", "cache-features", "demo")
# Tasks whose instruction decides what to do (the object, goal and long suites): `neon eval language`.
LANGUAGE_TASKS = tuple(t for axis in LANGUAGE_AXES for t in SUITES[f"g1_{axis}"])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="neon", description="Neon: a G1 VLA policy plugin for LeRobot")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="record, train and evaluate the CPU preset end to end")
    demo.add_argument("--out", default="outputs/demo", help="working folder (datasets, checkpoints, eval)")
    demo.add_argument("--steps", type=int, default=None, help="training steps (default: the demo's budget)")
    sub.add_parser(
        "policy-server",
        help="LeRobot's async-inference PolicyServer with neon allowed (see --help)",
        add_help=False,
    )
    sub.add_parser(
        "cache-features", help="run the frozen backbone over a dataset once (see --help)", add_help=False
    )
    data = sub.add_parser("data", help="dataset tools")
    data_sub = data.add_subparsers(dest="data_command", required=True)
    conv = data_sub.add_parser(
        "from-unitree-g1", help="convert a LeRobot unitree_g1 recording to Neon's layout"
    )
    conv.add_argument("src", help="root of the recorded LeRobot v3 dataset")
    conv.add_argument("--repo-id", required=True, help="the recorded dataset's repo id")
    conv.add_argument("--out", required=True, help="root of the converted dataset")
    conv.add_argument("--out-repo-id", default=None)
    conv.add_argument(
        "--control-mode", default="arms_only", choices=["arms_only", "upper_body", "whole_body"]
    )
    eef = data_sub.add_parser(
        "eef-stats", help="relative end-effector action statistics (for --policy.action_space=relative_eef)"
    )
    eef.add_argument("root", help="LeRobot v3 dataset folder (meta/stats.json gains action.relative_eef)")
    eef.add_argument("--chunk-size", type=int, default=16, help="the policy's chunk_size")
    chk = data_sub.add_parser("check", help="the pre-training checklist (LeRobot v3 or GR00T v2 layout)")
    chk.add_argument("root", help="dataset folder")
    chk.add_argument("--no-decode", action="store_true", help="skip decoding every video frame")
    chk.add_argument("--json", default=None, help="also write the report here")
    chk.add_argument(
        "--action-horizon", type=int, default=None, help="warn on episodes shorter than this (GR00T: 16, 50)"
    )
    groot = sub.add_parser("groot", help="GR00T interchange (LeRobot v2.1 + meta/modality.json)")
    groot_sub = groot.add_subparsers(dest="groot_command", required=True)
    gexp = groot_sub.add_parser("export", help="LeRobot v3 -> GR00T-flavoured LeRobot v2.1")
    gexp.add_argument("src")
    gexp.add_argument("out")
    gexp.add_argument("--vcodec", default="h264", help="codec of the per-episode mp4 files")
    gexp.add_argument(
        "--embodiment",
        default="new_embodiment",
        choices=["new_embodiment", "unitree_g1"],
        help="new_embodiment: Neon's groups + a GR00T modality config file; unitree_g1: GR00T's built-in "
        "G1 groups, keys and language column (from whole_body recordings)",
    )
    gexp.add_argument(
        "--action-horizon",
        type=int,
        default=None,
        help="GR00T's action horizon, to report shorter episodes (default 16; 50 for unitree_g1)",
    )
    gimp = groot_sub.add_parser("import", help="GR00T LeRobot v2.x -> LeRobot v3")
    gimp.add_argument("src")
    gimp.add_argument("out")
    synth_cli.add_parser(sub)
    sim = sub.add_parser("sim", help="the G1 sim's task suite")
    sim_sub = sim.add_subparsers(dest="sim_command", required=True)
    rec = sim_sub.add_parser("record", help="record a suite's multi-task dataset with the scripted expert")
    rec.add_argument(
        "--suite", required=True, help="g1_spatial, g1_object, g1_goal, g1_long, g1_loco, g1_all, or a task"
    )
    rec.add_argument("--episodes", type=int, required=True, help="episodes per task")
    rec.add_argument(
        "--out", required=True, help="root of the LeRobot v3 dataset to write (resumes if interrupted)"
    )
    rec.add_argument("--repo-id", default=None, help="default: neon/<suite> (commas become _)")
    rec.add_argument("--image-size", type=int, default=128)
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    rec.add_argument(
        "--every-instruction",
        action="store_true",
        help="record each scene once per thing its instruction could name (only the words differ)",
    )
    rec.add_argument(
        "--settle-steps",
        type=int,
        default=None,
        help="steps recorded after each success, the expert holding still (default 3)",
    )
    soup = sub.add_parser("soup", help="combine datasets of several robots into one G1-layout dataset")
    soup_sub = soup.add_subparsers(dest="soup_command", required=True)
    sb = soup_sub.add_parser("build", help="build the dataset a recipe describes (see soup/recipe.py)")
    sb.add_argument("recipe", help="recipe YAML")
    sb.add_argument("--out", required=True, help="output LeRobot v3 dataset folder (must not exist)")
    card = sub.add_parser("card", help="write a Neon model card (README.md) for a local checkpoint")
    card.add_argument("checkpoint", help="a .../pretrained_model folder")
    card.add_argument("--eval-info", default=None, help="an eval_info.json to report (default: next to it)")
    card.add_argument("--out", default=None, help="where to write (default: <checkpoint>/README.md)")
    ev = sub.add_parser("eval", help="evaluation")
    ev_sub = ev.add_subparsers(dest="eval_command", required=True)
    ol = ev_sub.add_parser(
        "open-loop", help="compare predicted with recorded actions on a dataset, with plots"
    )
    ol.add_argument("--policy.path", dest="policy_path", required=True)
    ol.add_argument("--dataset.repo_id", dest="repo_id", required=True)
    ol.add_argument("--dataset.root", dest="root", default=None)
    ol.add_argument("--episodes", type=int, nargs="+", default=None, help="episode indices (default: all)")
    ol.add_argument("--action-horizon", type=int, default=16, help="steps executed between two queries")
    ol.add_argument("--output-dir", "--output_dir", dest="output_dir", default="outputs/open_loop")
    inf = ev_sub.add_parser(
        "instruction-follow",
        help="per recorded scene, is the first chunk nearest the named object's expert chunk?",
    )
    inf.add_argument("--policy.path", dest="policy_path", required=True)
    inf.add_argument("--dataset.repo_id", dest="repo_id", required=True)
    inf.add_argument("--dataset.root", dest="root", required=True, help="a --every-instruction recording")
    inf.add_argument("--horizon", type=int, default=8, help="chunk steps compared")
    lang = ev_sub.add_parser(
        "language",
        help="closed loop in the sim: recorded and held-out phrasings, swaps, the first object chosen, nonsense",
    )
    lang.add_argument("--policy.path", dest="policy_path", required=True)
    lang.add_argument("--task", required=True, choices=LANGUAGE_TASKS, help="a task the instruction decides")
    lang.add_argument("--episodes", type=int, default=50, help="held-out scenes")
    lang.add_argument("--seed", type=int, default=5000, help="the first scene's seed")
    lang.add_argument("--image-size", type=int, default=128)
    lang.add_argument(
        "--wording",
        action="append",
        help="instead of the report: this text as the instruction in every scene, and what was carried out "
        "(repeatable)",
    )
    srv = sub.add_parser("serve", help="serve a checkpoint over HTTP (GET /health, POST /predict, ...)")
    srv.add_argument("--policy.path", dest="policy_path", required=True)
    srv.add_argument("--host", default="127.0.0.1", help="bind address (non-loopback needs --token)")
    srv.add_argument("--port", type=int, default=8300)
    srv.add_argument("--token", default=None, help="bearer token clients must send")
    srv.add_argument("--device", default="cpu")
    srv.add_argument("--queue-size", type=int, default=8, help="requests waiting beyond this get 503")
    srv.add_argument("--max-body-mb", type=float, default=16)
    srv.add_argument(
        "--max-batch",
        type=int,
        default=1,
        help="answer up to N queued whole-window requests with one forward (default 1: off; on 2 CPU "
        "cores batching lowered throughput, see benchmarks/serve_load.py; measure on your GPU)",
    )
    srv.add_argument(
        "--narrate",
        action="store_true",
        help='requests with "narrate": true also get one sentence on what the robot is about to do '
        "(VLM backbones; GET /narration/<id>)",
    )
    srv.add_argument(
        "--speech",
        action="store_true",
        help='and "speech": true speaks it as WAV (Qwen2.5-Omni; implies --narrate)',
    )
    dep = sub.add_parser("deploy-sim", help="run the sim G1 through client, server and safety layer")
    dep.add_argument("--policy.path", dest="policy_path", required=True)
    dep.add_argument("--task", default="reach_point")
    dep.add_argument("--episodes", type=int, default=10)
    dep.add_argument("--seed", type=int, default=5000)
    dep.add_argument(
        "--realtime", action="store_true", help="wall-clock loop with real latency (default: lockstep)"
    )
    dep.add_argument("--schedule", default="linear", choices=["linear", "exp", "step", "rtc"])
    dep.add_argument(
        "--encoding", default="jpeg", choices=["jpeg", "png", "raw"], help="how the client sends frames"
    )
    for p in (srv, dep):
        p.add_argument(
            "--display",
            nargs="?",
            const="",
            default=None,
            metavar="FILE.rrd",
            help="live view with rerun: alone, open a viewer; with a .rrd path, record to that file",
        )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if rest and args.command not in FORWARDS_REST:
        parser.error(f"unrecognized arguments for `neon {args.command}`: {' '.join(rest)}")
    if args.command == "serve":
        from .serving.access import check_bind

        check_bind(args.host, args.token)  # before the server (torch, the policy) is even imported
        from .serving.server import serve

        serve(
            args.policy_path,
            args.host,
            args.port,
            args.token,
            args.device,
            args.queue_size,
            args.max_body_mb,
            args.max_batch,
            display=args.display,
            narrate=args.narrate,
            speech=args.speech,
        )
        return 0
    if args.command == "deploy-sim":
        from .serving.deploy_sim import deploy_sim

        r = deploy_sim(
            args.policy_path,
            args.task,
            args.episodes,
            args.seed,
            lockstep=not args.realtime,
            schedule=args.schedule,
            encoding=args.encoding,
            display=args.display,
        )
        print(json.dumps(r))
        return 0
    if args.command == "eval" and args.eval_command == "instruction-follow":
        from .evaluation.instruction_follow import instruction_follow

        print(json.dumps(instruction_follow(args.policy_path, args.repo_id, args.root, args.horizon)))
        return 0
    if args.command == "eval" and args.eval_command == "language":
        from .evaluation.language_eval import language_report, wording_report
        from .evaluation.policy_actor import PolicyActor

        seeds = list(range(args.seed, args.seed + args.episodes))
        actor = PolicyActor(args.policy_path)
        if args.wording:
            print(json.dumps(wording_report(actor, args.task, seeds, args.wording, args.image_size)))
        else:
            print(json.dumps(language_report(actor, args.task, seeds, args.image_size)))
        return 0
    if args.command == "eval":
        from .evaluation.open_loop import open_loop_eval

        r = open_loop_eval(
            args.policy_path, args.repo_id, args.root, args.episodes, args.action_horizon, args.output_dir
        )
        print(json.dumps({"overall": r["overall"], "per_group": r["per_group"]}, indent=2))
        print(f"report and plots: {args.output_dir}")
        return 0
    if args.command == "card":
        from pathlib import Path

        from .evaluation.checkpoint import checkpoint_card

        out = Path(args.out or Path(args.checkpoint) / "README.md")
        out.write_text(checkpoint_card(args.checkpoint, args.eval_info))
        print(f"model card: {out}")
        return 0
    if args.command == "policy-server":
        from .serving.lerobot_async import main as policy_server_main

        return policy_server_main(rest)
    if args.command == "synth":
        return synth_cli.run(args)
    if args.command == "sim":
        from .sim.record import record_suite

        r = record_suite(
            args.suite,
            args.episodes,
            args.out,
            image_size=args.image_size,
            seed=args.seed,
            workers=args.workers,
            repo_id=args.repo_id,
            every_instruction=args.every_instruction,
            settle_steps=args.settle_steps,
        )
        print(json.dumps(r, indent=2))
        return 0
    if args.command == "soup":
        from .soup.build import build_soup
        from .soup.recipe import load_recipe

        report = build_soup(load_recipe(args.recipe), args.out)
        for name, r in report["sources"].items():
            print(
                f"{name}: {r['episodes_written']} episodes ({r['episodes_in_source']} in source), "
                f"{r['frames_written']} frames ({100 * r['frame_share']:.0f}%), fps {r['fps']}, "
                f"{len(r['valid_columns'])}/{len(report['columns'])} columns valid"
            )
        print(f"report: {args.out}/meta/soup_report.json")
        return 0
    if args.command == "groot":
        if args.groot_command == "export":
            from .groot.export import export_groot

            r = export_groot(
                args.src,
                args.out,
                args.vcodec,
                embodiment=args.embodiment,
                action_horizon=args.action_horizon,
            )
        else:
            from .groot.importer import import_groot

            r = import_groot(args.src, args.out)
        print(json.dumps({k: v for k, v in r.items() if not k.endswith("names")}, indent=2))
        return 0
    if args.command == "data" and args.data_command == "check":
        from .data.checks import check_dataset, print_report

        report = check_dataset(
            args.root, decode_videos=not args.no_decode, action_horizon=args.action_horizon
        )
        print_report(report)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(report, f, indent=2)
        # Read-only command: skip interpreter teardown, where a native library once aborted the
        # process ("terminate called without an active exception") after the report was complete.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1 if report["errors"] else 0)
    if args.command == "data" and args.data_command == "eef-stats":
        from .data.eef_stats import write_relative_eef_stats

        r = write_relative_eef_stats(args.root, args.chunk_size)
        print(f"{r['frames']} frames; relative-EE action std per column:")
        for name, std in zip(r["names"], r["stats"]["std"], strict=True):
            print(f"  {name:<18} {std:.4f}")
        return 0
    if args.command == "data":
        from .data.from_unitree_g1 import convert_unitree_g1_dataset

        print(
            convert_unitree_g1_dataset(args.src, args.repo_id, args.out, args.control_mode, args.out_repo_id)
        )
        return 0
    if args.command == "cache-features":
        from .data.cache_cli import cache_features

        sys.argv = [f"neon {args.command}", *rest]  # LeRobot's config parser reads sys.argv
        cache_features()
        return 0
    if args.command == "demo":
        from .demo import run_demo

        return run_demo(args.out, steps=args.steps, extra=rest)
    return 1


if __name__ == "__main__":
    sys.exit(main())
