#!/usr/bin/env python3
"""The engine's scaling on a generated solid: runs `armsim bench --solid --elements N`
for each N (default 1 000, 10 000, 100 000), keeps the JSON lines in
docs/img/solid_scaling.jsonl and draws docs/img/solid_scaling.png: the wall time
per simulated second and the peak memory against N (log-log, with the linear
trend through the smallest N for reference).

    .venv/bin/python scripts/bench_solid_scaling.py [--armsim target/release/armsim] [--elements 1000,10000,100000] [--rounds 5]

Each N is timed in `--rounds` interleaved rounds of one thread and all threads
(`armsim bench --solid --rounds`), the best round of each kept: the host's slow
spells fall on both.

A benchmark, not a test: the figures go in docs/benchmarks.md with the machine.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--armsim", default=str(ROOT / "target/release/armsim"))
    ap.add_argument("--elements", default="1000,10000,100000")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "docs/img/solid_scaling"))
    args = ap.parse_args()
    try:
        counts = [int(n) for n in args.elements.split(",")]
    except ValueError:
        print(f"bench_solid_scaling: --elements {args.elements}: not a list of integers", file=sys.stderr)
        return 1
    rows = []
    for n in counts:
        print(f"N = {n} ...", file=sys.stderr, flush=True)
        p = subprocess.run([args.armsim, "bench", "--solid", "--elements", str(n),
                            "--rounds", str(args.rounds)],
                           capture_output=True, text=True)
        if p.returncode != 0:
            print(f"bench_solid_scaling: armsim failed for N = {n}: {p.stderr.strip()}", file=sys.stderr)
            return 1
        row = json.loads(p.stdout.strip().splitlines()[-1])
        print(json.dumps(row))
        rows.append(row)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out.with_suffix(".jsonl"), "".join(json.dumps(r) + "\n" for r in rows).encode())
    plot(rows, out.with_suffix(".png"))
    return 0


def write_atomic(path: Path, data: bytes) -> None:
    """Writes into a temporary file beside `path`, then renames it into place."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.fchmod(fd, 0o644)  # mkstemp's 0600 would keep the figures from other readers
    with os.fdopen(fd, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def plot(rows, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["elements"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for key, label in [("ns_per_element_cycle_1_thread", "1 thread"),
                       ("ns_per_element_cycle_all_threads", f"{rows[0]['threads']} threads")]:
        # Wall time per simulated second: ns per element cycle × N / Δt.
        cost = [r[key] * 1e-9 * r["elements"] / r["dt_s"] for r in rows]
        a.loglog(n, cost, "o-", label=label)
    base = rows[0]["ns_per_element_cycle_1_thread"] * 1e-9 * rows[0]["elements"] / rows[0]["dt_s"]
    a.loglog(n, [base * k / n[0] for k in n], "k:", label="linear in N")
    a.set_xlabel("hexahedra N")
    a.set_ylabel("wall time per simulated second (s)")
    a.set_title("cost (Δt fixed by the 10 mm element)")
    a.legend()
    mem = [r["peak_rss_mb"] for r in rows]
    b.loglog(n, mem, "o-", label="peak RSS")
    b.loglog(n, [mem[-1] * k / n[-1] for k in n], "k:", label="linear in N")
    b.set_xlabel("hexahedra N")
    b.set_ylabel("peak memory (MB)")
    b.set_title("memory")
    b.legend()
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(main())
