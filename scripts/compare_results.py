#!/usr/bin/env python3
"""Compare two `armsim matrix` result folders: are the simulations bit-identical?

A refactoring must not change what a simulation computes. This compares, for every
`sim<id>/` present in either folder:
  timeseries.csv  the header, and every value as a binary64 (the text may differ:
                  "1e-300" and "0.000…1" are the same number, so values are parsed)
  summary.json    every key, values exactly, except the timing keys (wall and CPU
                  times, real-time factor), which measure the machine, not the model
  plot.png        byte for byte (the plot is drawn from the same numbers)
and exits 1 listing every difference, 0 if there is none.

Usage:
  scripts/compare_results.py BEFORE_DIR AFTER_DIR [--rename OLD=NEW ...]
  scripts/compare_results.py --run BEFORE_ARMSIM AFTER_ARMSIM [--sims 1-34] [--fmu PATH] [--rename OLD=NEW ...]
      runs `matrix` with each binary into a temporary folder first, then compares.
  --rename OLD=NEW: a CSV column renamed between the two (repeatable); its values
      are still compared, under the new name. NEW may list alternatives, NEW1|NEW2,
      when the new name depends on the file (the one the after file has is used).
"""
import json
import math
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

TIMING_KEYS = {"wall_time_s", "fe_time_s", "controller_time_s", "real_time_factor"}


def bits(text):
    """The binary64 bits of a CSV field (NaN payloads compared as one NaN)."""
    x = float(text)
    if math.isnan(x):
        return "nan"
    return struct.pack("<d", x)


def compare_csv(a, b, name, problems, renames):
    la, lb = a.read_text().splitlines(), b.read_text().splitlines()
    if la and lb:
        after_cols = set(lb[0].split(","))
        def renamed(c):
            options = renames.get(c, [c])
            return next((o for o in options if o in after_cols), options[0])
        la[0] = ",".join(renamed(c) for c in la[0].split(","))
    if not la or not lb or la[0] != lb[0]:
        problems.append(f"{name}: headers differ")
        return
    if len(la) != len(lb):
        problems.append(f"{name}: {len(la)} vs {len(lb)} lines")
        return
    cols = la[0].split(",")
    for row, (ra, rb) in enumerate(zip(la[1:], lb[1:]), start=2):
        fa, fb = ra.split(","), rb.split(",")
        if len(fa) != len(fb):
            problems.append(f"{name}:{row}: {len(fa)} vs {len(fb)} fields")
            return
        for c, (x, y) in enumerate(zip(fa, fb)):
            if bits(x) != bits(y):
                problems.append(f"{name}:{row}: {cols[c]} {x} vs {y}")
                return


def compare_summary(a, b, name, problems):
    sa, sb = json.loads(a.read_text()), json.loads(b.read_text())
    for k in sorted(set(sa) | set(sb)):
        if k in TIMING_KEYS:
            continue
        if sa.get(k, "<missing>") != sb.get(k, "<missing>"):
            problems.append(f"{name}: {k}: {sa.get(k, '<missing>')} vs {sb.get(k, '<missing>')}")


def compare_dirs(before, after, renames):
    problems = []
    sims = sorted({p.name for d in (before, after) for p in d.glob("sim*") if p.is_dir()})
    if not sims:
        problems.append(f"no sim*/ folders in {before} or {after}")
    for sim in sims:
        a, b = before / sim, after / sim
        for f in ("timeseries.csv", "summary.json", "plot.png"):
            fa, fb = a / f, b / f
            name = f"{sim}/{f}"
            if not fa.is_file() or not fb.is_file():
                problems.append(f"{name}: missing in {'before' if not fa.is_file() else 'after'}")
            elif f.endswith(".csv"):
                compare_csv(fa, fb, name, problems, renames)
            elif f.endswith(".json"):
                compare_summary(fa, fb, name, problems)
            elif fa.read_bytes() != fb.read_bytes():
                problems.append(f"{name}: bytes differ")
    return sims, problems


def run_matrix(armsim, out, sims, fmu):
    cmd = [armsim, "matrix", "--sims", sims, "--quiet", "--out", str(out)]
    cmd += ["--fmu", fmu] if fmu else ["--in-process"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def main(argv):
    # --rename OLD=NEW may come anywhere, any number of times.
    renames, rest = {}, []
    i = 0
    while i < len(argv):
        if argv[i] == "--rename" and i + 1 < len(argv) and "=" in argv[i + 1]:
            old, new = argv[i + 1].split("=", 1)
            renames[old] = new.split("|")
            i += 2
        else:
            rest.append(argv[i])
            i += 1
    argv = rest
    if len(argv) >= 3 and argv[0] == "--run":
        before_bin, after_bin, rest = argv[1], argv[2], argv[3:]
        opts = dict(zip(rest[::2], rest[1::2]))
        sims = opts.get("--sims", "1-34")
        with tempfile.TemporaryDirectory() as tmp:
            before, after = Path(tmp, "before"), Path(tmp, "after")
            run_matrix(before_bin, before, sims, opts.get("--fmu"))
            run_matrix(after_bin, after, sims, opts.get("--fmu"))
            sims_seen, problems = compare_dirs(before, after, renames)
    elif len(argv) == 2:
        sims_seen, problems = compare_dirs(Path(argv[0]), Path(argv[1]), renames)
    else:
        print(__doc__, file=sys.stderr)
        return 2
    for p in problems:
        print(f"differs: {p}")
    print(f"compare_results: {len(sims_seen)} simulations, {len(problems)} differences")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
