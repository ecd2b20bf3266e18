"""`neon synth ...` sub-commands: generate, idm train|label, validate."""

from __future__ import annotations

import json
from pathlib import Path


def add_parser(sub) -> None:
    synth = sub.add_parser("synth", help="synthetic data: generate, IDM pseudo-labels, physics filter")
    s = synth.add_subparsers(dest="synth_command", required=True)
    gen = s.add_parser("generate", help="roll the scripted expert in randomised scenes from a spec YAML")
    gen.add_argument("spec")
    gen.add_argument("--out", required=True, help="root of the LeRobot v3 dataset to write")
    gen.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    gen.add_argument("--repo-id", default=None)
    idm = s.add_parser("idm", help="inverse dynamics model")
    idm_sub = idm.add_subparsers(dest="idm_command", required=True)
    tr = idm_sub.add_parser("train", help="train on a dataset with actions")
    tr.add_argument("--dataset", required=True, help="root of a LeRobot v3 dataset (the seed demos)")
    tr.add_argument("--out", required=True, help="folder for idm.safetensors + idm_config.json")
    tr.add_argument("--gap", type=int, default=4, help="k: frames t and t+k, chunk of k actions")
    tr.add_argument("--steps", type=int, default=2000)
    tr.add_argument("--random-trunk", action="store_true", help="random CNN instead of ImageNet weights")
    tr.add_argument("--image-size", type=int, default=224, help="frames are resized to this for the CNN")
    lb = idm_sub.add_parser("label", help="pseudo-label action-free episodes")
    lb.add_argument("--idm", required=True)
    lb.add_argument(
        "--input", required=True, help="a LeRobot v3 dataset (actions ignored) or a folder of mp4 + txt"
    )
    lb.add_argument("--out", required=True)
    lb.add_argument("--no-state", action="store_true", help="ignore recorded state (estimate it from frames)")
    lb.add_argument("--fps", type=float, default=None, help="fps of the mp4 clips (default: the IDM's)")
    val = s.add_parser(
        "validate", help="physics filter: replay each episode in its scene, keep the valid ones"
    )
    val.add_argument("dataset")
    val.add_argument("--out", required=True, help="root of the accepted subset")
    val.add_argument("--max-joint-speed", type=float, default=None, help="rad/s between targets")
    val.add_argument("--penetration-m", type=float, default=None, help="deepest tolerated contact (m)")


def run(args) -> int:
    if args.synth_command == "generate":
        from .generate import generate

        r = generate(args.spec, args.out, workers=args.workers, repo_id=args.repo_id)
    elif args.synth_command == "validate":
        from .validate import FilterConfig, NothingAccepted, validate

        cfg = FilterConfig()
        if args.max_joint_speed is not None:
            cfg.max_joint_speed = args.max_joint_speed
        if args.penetration_m is not None:
            cfg.penetration_m = args.penetration_m
        try:
            r = validate(args.dataset, args.out, cfg)
        except NothingAccepted as e:
            r = e.report
        print(
            f"accepted {r['accepted']}/{r['episodes']} ({r['yield']:.0%}); rejected by reason: {r['reasons']}"
        )
        if not r["accepted"]:
            print(f"nothing passed: no dataset written at {args.out}")
            return 1
        r = {k: v for k, v in r.items() if k != "episodes_detail"}
    elif args.idm_command == "train":
        from .idm import train_idm

        r = train_idm(
            args.dataset,
            args.out,
            gap=args.gap,
            steps=args.steps,
            pretrained=not args.random_trunk,
            image_size=args.image_size,
        )
    else:
        from .idm import label_dataset, label_videos

        if (Path(args.input) / "meta" / "info.json").is_file():
            r = label_dataset(args.idm, args.input, args.out, use_state=not args.no_state)
        else:
            r = label_videos(args.idm, args.input, args.out, fps=args.fps)
    print(json.dumps(r, indent=2))
    return 0
