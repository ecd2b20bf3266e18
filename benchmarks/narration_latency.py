"""Narration and speech cost per request on the tiny twins (pipeline cost only: random weights, so
every narration runs to its token cap), and what a narration running beside the control path does
to the action chunk's latency.

    python benchmarks/narration_latency.py [--runs 5] [--tokens 40] [--speech-tokens 50]

Per VLM family: narration (greedy, `--tokens` new tokens) p50 ms and tokens/s. For Qwen2.5-Omni also
speech (`--speech-tokens` codec tokens -> talker -> DiT + BigVGAN, 50 codec tokens per second of
audio) p50 ms and the seconds of audio made. Then the Omni policy's `predict_action_chunk` p50 alone
and while narrations run back to back on a second thread, as `neon serve --narrate` runs them
(they share the CPU cores: the chunk never waits for a narration, but it competes for compute).
Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time

import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.model.narration import OMNI_SAMPLE_RATE
from lerobot_policy_neon.modeling_neon import NeonPolicy

CAM = "observation.images.ego_view"
FAMILIES = {"qwen2_5_vl": 56, "qwen3_vl": 64, "qwen2_5_omni": 56, "smolvlm": 64}


def policy_for(family: str, image: int, tokens: int, speech_tokens: int) -> NeonPolicy:
    inp = {
        CAM: PolicyFeature(FeatureType.VISUAL, (3, image, image)),
        "observation.state": PolicyFeature(FeatureType.STATE, (17,)),
    }
    cfg = NeonConfig(
        backbone=f"tiny:{family}",
        image_size=image,
        device="cpu",
        input_features=inp,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (17,))},
        narrate=True,
        speech=family == "qwen2_5_omni",
        narration_max_tokens=tokens,
        speech_max_tokens=speech_tokens,
    )
    return NeonPolicy(cfg).eval()


def window_batch(image: int) -> dict:
    g = torch.Generator().manual_seed(0)
    return {
        CAM: torch.rand(1, 4, 3, image, image, generator=g),
        "observation.state": torch.randn(1, 17, generator=g),
        "task": ["touch the red block"],
    }


def p50_ms(fn, runs: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--tokens", type=int, default=40, help="narration token cap")
    ap.add_argument("--speech-tokens", type=int, default=50, help="codec token cap (50 per second of audio)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out: dict = {"narration_ms_p50": {}, "narration_tokens_per_s": {}}
    print(
        f"tiny twins, random weights, {args.threads} CPU threads, one camera x 4 frames, median of {args.runs}"
    )
    print("| family | narration ms (p50) | tokens/s |")
    print("|---|---|---|")
    for family, image in FAMILIES.items():
        policy = policy_for(family, image, args.tokens, args.speech_tokens)
        batch = window_batch(image)
        said = policy.narrate(batch)
        ms = p50_ms(lambda p=policy, b=batch: p.narrate(b), args.runs)
        out["narration_ms_p50"][family] = round(ms, 1)
        out["narration_tokens_per_s"][family] = round(said.tokens / (ms / 1e3), 1)
        print(f"| {family} | {ms:.1f} | {said.tokens / (ms / 1e3):.0f} |")
    omni = policy_for("qwen2_5_omni", 56, args.tokens, args.speech_tokens)
    batch = window_batch(56)
    audio_s = len(omni.narrate(batch, speech=True).audio) / OMNI_SAMPLE_RATE
    speech_ms = p50_ms(lambda: omni.narrate(batch, speech=True), args.runs)
    print(
        f"\nOmni speech: {speech_ms:.1f} ms p50 for {audio_s:.2f} s of audio ({args.speech_tokens} codec tokens cap)"
    )

    def chunk():
        omni.predict_action_chunk(batch)

    alone = p50_ms(chunk, 4 * args.runs)
    stop = threading.Event()

    def narrate_back_to_back():
        while not stop.is_set():
            omni.narrate(batch)

    side = threading.Thread(target=narrate_back_to_back, daemon=True)
    side.start()
    beside = p50_ms(chunk, 4 * args.runs)
    stop.set()
    side.join()
    print(
        f"Omni action chunk: {alone:.1f} ms p50 alone, {beside:.1f} ms p50 with narrations running beside it"
    )
    out |= {
        "speech_ms_p50": round(speech_ms, 1),
        "speech_audio_s": round(audio_s, 2),
        "chunk_ms_p50_alone": round(alone, 1),
        "chunk_ms_p50_while_narrating": round(beside, 1),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
