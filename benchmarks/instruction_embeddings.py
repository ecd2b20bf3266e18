"""How much of the CPU preset's instruction embedding carries the colour in `push_color`?

    python benchmarks/instruction_embeddings.py [--text-encoder sentence-transformers/all-MiniLM-L6-v2]

Embeds every push_color instruction (each phrasing template x each colour) with the CPU preset's
frozen sentence encoder and splits the embeddings' variance into the part explained by the colour
(the only part the task needs) and the part explained by the phrasing, plus the mean cosine between
instructions that differ only in colour and between ones that differ only in phrasing.
Last line: JSON.
"""

from __future__ import annotations

import argparse
import itertools
import json

import torch
import torch.nn.functional as F

from lerobot_policy_neon.model.backbones.sentence_encoder import SentenceEncoder
from lerobot_policy_neon.sim.tasks import COLORS, PushColor


def variance_shares(emb: torch.Tensor) -> dict:
    """emb (templates, colours, D) -> shares of the total variance explained by colour and template."""
    mean = emb.mean((0, 1))
    total = ((emb - mean) ** 2).sum(-1).mean()
    colour = ((emb.mean(0) - mean) ** 2).sum(-1).mean()
    template = ((emb.mean(1) - mean) ** 2).sum(-1).mean()
    return {
        "colour_share": round(float(colour / total), 3),
        "template_share": round(float(template / total), 3),
    }


def mean_cosine(pairs) -> float:
    return round(float(torch.stack([F.cosine_similarity(a, b, dim=0) for a, b in pairs]).mean()), 3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--text-encoder", default="sentence-transformers/all-MiniLM-L6-v2")
    args = ap.parse_args()
    encoder = SentenceEncoder(args.text_encoder)
    texts = [t.format(color=c) for t in PushColor.templates for c in COLORS]
    emb = encoder(texts).view(len(PushColor.templates), len(COLORS), -1)
    n_t, n_c = emb.shape[:2]
    report = {
        "text_encoder": args.text_encoder,
        "instructions": len(texts),
        **variance_shares(emb),
        "cosine_colour_differs": mean_cosine(
            (emb[t, a], emb[t, b]) for t in range(n_t) for a, b in itertools.combinations(range(n_c), 2)
        ),
        "cosine_phrasing_differs": mean_cosine(
            (emb[a, c], emb[b, c]) for c in range(n_c) for a, b in itertools.combinations(range(n_t), 2)
        ),
    }
    print(
        f"{report['instructions']} push_color instructions through {args.text_encoder}: colour explains "
        f"{100 * report['colour_share']:.0f}% of the embedding variance, phrasing {100 * report['template_share']:.0f}%; "
        f"mean cosine {report['cosine_colour_differs']} between instructions that differ only in colour, "
        f"{report['cosine_phrasing_differs']} between ones that differ only in phrasing"
    )
    print(json.dumps(report))


if __name__ == "__main__":
    main()
