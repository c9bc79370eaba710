#!/usr/bin/env python3
"""Overlay the elbow angle of two closed-loop runs and compare them.

Usage:
  scripts/overlay_runs.py A_DIR B_DIR [--labels A,B] [--out FIGURE.png] [--title TEXT]

A_DIR and B_DIR are `armsim run` result folders (`<out>/sim<id>/`, with
timeseries.csv and summary.json). Prints, for each run and for the difference:
  peak        the largest |θ − θ(0)| after t = 0, as the angle and its time
  final       θ at the last sample
  lag         the time shift of B against A that maximises the cross-correlation of
              the two angle traces (means removed), over the part from A's peak to
              the end, for shifts within ±200 ms; positive: B lags A
  rms         the RMS of θ_B − θ_A over the common samples
and writes the overlay (angle against time, and the difference) to FIGURE.png.
Both runs must be sampled on the same macro-step grid (armsim writes every 1 ms).
"""
import argparse
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(folder):
    path = Path(folder) / "timeseries.csv"
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"overlay_runs: {path}: {e.strerror}")
    for col in ("time_s", "elbow_angle_deg"):
        if not rows or col not in rows[0]:
            sys.exit(f"overlay_runs: {path}: no column {col}")
    t = np.array([float(r["time_s"]) for r in rows])
    theta = np.array([float(r["elbow_angle_deg"]) for r in rows])
    summary = {}
    try:
        summary = json.loads((Path(folder) / "summary.json").read_text())
    except (OSError, ValueError):
        pass
    return t, theta, summary


def peak(t, theta):
    k = int(np.argmax(np.abs(theta - theta[0])))
    return theta[k], t[k], k


def lag(t, a, b, start, window=0.2):
    """Shift of b against a [s] maximising their cross-correlation from `start` on."""
    dt = t[1] - t[0]
    n = int(round(window / dt))
    a = a[start:] - a[start:].mean()
    b = b[start:] - b[start:].mean()
    best, best_s = -np.inf, 0
    for s in range(-n, n + 1):
        if s >= 0:
            x, y = a[: len(a) - s], b[s:]
        else:
            x, y = a[-s:], b[: len(b) + s]
        if len(x) < 10:
            continue
        c = float(np.dot(x, y)) / len(x)
        if c > best:
            best, best_s = c, s
    return best_s * dt


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--labels", default=None)
    p.add_argument("--out", default="overlay.png")
    p.add_argument("--title", default=None)
    args = p.parse_args()
    ta, a, sa = load(args.a)
    tb, b, sb = load(args.b)
    n = min(len(ta), len(tb))
    if n < 2 or np.max(np.abs(ta[:n] - tb[:n])) > 1e-9:
        sys.exit("overlay_runs: the two runs are not sampled at the same times")
    t, a, b = ta[:n], a[:n], b[:n]
    labels = (args.labels or f"{args.a},{args.b}").split(",")
    if len(labels) != 2:
        sys.exit(f"overlay_runs: --labels {args.labels!r}: give two names, A,B")
    pa, tpa, ka = peak(t, a)
    pb, tpb, _ = peak(t, b)
    shift = lag(t, a, b, ka)
    rms = float(np.sqrt(np.mean((b - a) ** 2)))
    for name, pk, tp, x, s in ((labels[0], pa, tpa, a, sa), (labels[1], pb, tpb, b, sb)):
        extra = ""
        if s.get("complete") is False:
            extra = f" (incomplete: {s.get('stopped_by')})"
        print(f"{name}: peak {pk:.3f}° at {tp:.3f} s, final {x[-1]:.3f}°{extra}")
    print(f"difference ({labels[1]} − {labels[0]}): peak {pb - pa:+.3f}°, "
          f"time of peak {1e3 * (tpb - tpa):+.0f} ms, final {b[-1] - a[-1]:+.3f}°, "
          f"lag {1e3 * shift:+.0f} ms, rms {rms:.3f}°")
    fig, (ax, ad) = plt.subplots(2, 1, figsize=(8, 6), sharex=True,
                                 gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(t, a, label=labels[0])
    ax.plot(t, b, label=labels[1], linestyle="--")
    ax.set_ylabel("elbow angle (deg)")
    ax.legend()
    ax.grid(alpha=0.3)
    if args.title:
        ax.set_title(args.title)
    ad.plot(t, b - a, color="k")
    ad.set_ylabel(f"{labels[1]} − {labels[0]} (deg)")
    ad.set_xlabel("time (s)")
    ad.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(args.out)
    tmp = out.with_name(out.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
