#!/usr/bin/env python3
"""Overlays the passive moment–angle curves of several `armsim run` results.

Each argument is a run's folder (or its summary.json) with a `quasi_static_curve`
(passive simulations 1 and 2), optionally labelled as LABEL=PATH. Draws the mean of
the outbound and return moments against the angle, with the loop (outbound and
return) shaded, into --out (PNG).

    .venv/bin/python scripts/plot_passive_curves.py hinge=results/sim1 contact=results_contact/sim1 --out passive.png
"""

import argparse
import json
import os
import sys
from pathlib import Path


def load(arg: str):
    label, _, path = arg.rpartition("=")
    p = Path(path)
    if p.is_dir():
        p = p / "summary.json"
    try:
        summary = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"plot_passive_curves: {p}: {e}")
    curve = summary.get("quasi_static_curve")
    if not curve:
        sys.exit(f"plot_passive_curves: {p}: no quasi_static_curve (not a passive simulation)")
    if not label:
        label = f"sim {summary.get('id')}, {summary.get('lower_arm', '?')} arm, {summary.get('elbow_joint', '?')} elbow"
    return label, curve


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="[LABEL=]run folder or summary.json")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="passive elbow moment")
    args = ap.parse_args()
    runs = [load(a) for a in args.runs]

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, curve in runs:
        a = [c["angle_deg"] for c in curve]
        ax.plot(a, [c["moment_nm"] for c in curve], label=label)
        ax.fill_between(a, [c["outbound_nm"] for c in curve], [c["return_nm"] for c in curve], alpha=0.2)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("elbow angle (deg)")
    ax.set_ylabel("drive moment (N m), flexion positive")
    ax.set_title(args.title)
    ax.legend()
    fig.tight_layout()
    out = Path(args.out)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
