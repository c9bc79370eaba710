#!/usr/bin/env python3
"""Run an `armsim sweep` study on a Ray cluster: one Ray task per point, each running
the armsim binary on that one point (`armsim sweep STUDY --points K`), the rows
gathered into DIR/sweep.csv -- the same bytes `armsim sweep STUDY --out DIR` writes
on one machine (docs/sweeps.md).

    .venv/bin/python scripts/sweep_ray.py examples/sweep_gains.json --out results/sweep
    .venv/bin/python scripts/sweep_ray.py STUDY --out DIR --address HEAD:6379

Without --address a local Ray cluster is started (and stopped at the end). Nothing of
the sweep is implemented here: the points, their runs and the rows are armsim's; this
script only counts the points (`--count`), hands them out and puts the rows together
in point order. Rows are keyed by their point, so a task Ray runs again after losing
its worker replaces its row rather than adding one.

How the binary reaches the nodes: by default it is shipped. A staging folder holding
a copy of the armsim binary and the study (with the scenario file and the FMU it
names, at the same relative paths) becomes the tasks' Ray `runtime_env` working_dir:
Ray uploads it to the cluster once and unpacks it on each node, where the tasks run
in it. With --installed nothing is shipped: --armsim and the study must be at the
same paths on every node (an install there, or a shared file system).

Ray is installed into this Python's environment if missing (pinned below), like
scripts/bench_vs_mujoco.py does for MuJoCo. Every node of a multi-node cluster must
run the same Ray and Python versions (Ray's own requirement).
"""
import argparse
import importlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# The version tests/python/test_sweep_ray.py was run with.
PINNED = ["ray==2.60.0"]
# How often Ray runs a point again whose worker died (a lost node, an OOM kill).
MAX_RETRIES = 3


def ensure_ray():
    try:
        return importlib.import_module("ray")
    except ImportError:
        print(f"installing {' '.join(PINNED)} into {sys.prefix} ...", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", *PINNED], check=True)
        importlib.invalidate_caches()
        return importlib.import_module("ray")


def count_points(armsim, study):
    out = subprocess.run([str(armsim), "sweep", str(study), "--count"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(out.stderr.strip() or f"{armsim} sweep --count failed")
    return int(out.stdout.strip())


def referenced_files(study):
    """The files the study names by a relative path (resolved, like armsim does,
    from the study's folder): its scenario file and its FMU."""
    doc = json.loads(study.read_text())
    names = []
    if isinstance(doc.get("scenario"), str):
        names.append(doc["scenario"])
    controller = doc.get("controller")
    if isinstance(controller, dict) and isinstance(controller.get("fmu"), str):
        names.append(controller["fmu"])
    return names


def stage(armsim, study, folder):
    """The working_dir shipped to the nodes: `armsim`, and `study/` holding the study
    file and what it names. Returns the study's path inside the folder."""
    bin_path = folder / "armsim"
    shutil.copy2(armsim, bin_path)
    # The debug info is most of the binary's 50 MB; the nodes do not need it.
    if shutil.which("strip"):
        subprocess.run(["strip", "--strip-debug", str(bin_path)], check=False)
    study_dir = folder / "study"
    study_dir.mkdir()
    shutil.copy2(study, study_dir / study.name)
    for name in referenced_files(study):
        if Path(name).is_absolute():
            continue  # the same path on every node (like --installed)
        target = (study_dir / name).resolve()
        if study_dir.resolve() not in target.parents:
            sys.exit(f"sweep_ray: {study}: {name!r} lies outside the study's folder; "
                     "use an absolute path on every node, or --installed")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(study.parent / name, target)
    return Path("study") / study.name


def run_point(k, armsim, study):
    """One point: `armsim sweep STUDY --points K` into a temporary folder; returns
    (header, row) as the text of sweep.csv's two lines."""
    if not os.access(armsim, os.X_OK):
        # In case the unpacked working_dir lost the mode bits of the copy.
        os.chmod(armsim, 0o755)
    with tempfile.TemporaryDirectory(prefix=f"armsim-point{k}-") as out:
        # --jobs 1: one core per task, as Ray reserved (num_cpus=1).
        cmd = [str(armsim), "sweep", str(study), "--points", str(k), "--out", out,
               "--quiet", "--jobs", "1"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"point {k}: {' '.join(cmd)}: {r.stderr.strip()}")
        lines = Path(out, "sweep.csv").read_text().splitlines()
    if len(lines) != 2:
        raise RuntimeError(f"point {k}: sweep.csv has {len(lines)} lines, not a header and a row")
    return lines[0], lines[1]


def write_atomic(path, text):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.tmp-")
    try:
        with os.fdopen(fd, "w", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="writes OUT/sweep.csv")
    ap.add_argument("--address", help="a running Ray cluster (HEAD:6379, or 'auto'); "
                    "default: start a local one")
    ap.add_argument("--armsim", type=Path, default=ROOT / "target" / "release" / "armsim",
                    help="the armsim binary (default: target/release/armsim)")
    ap.add_argument("--installed", action="store_true",
                    help="ship nothing: --armsim and the study are at these paths on every node")
    args = ap.parse_args(argv)
    armsim = args.armsim.resolve()
    study = args.study.resolve()
    if not armsim.is_file():
        sys.exit(f"sweep_ray: {armsim}: no armsim binary "
                 "(cargo build --release -p solver --bin armsim)")
    n = count_points(armsim, study)  # also checks the study file, with armsim's messages
    ray = ensure_ray()
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(run_point)
    with tempfile.TemporaryDirectory(prefix="armsim-ray-") as staging:
        if args.installed:
            runtime_env, remote_bin, remote_study = None, armsim, study
        else:
            remote_study = stage(armsim, study, Path(staging))
            runtime_env = {"working_dir": staging}
            # Relative: the task runs in the unpacked working_dir ("./": not a PATH
            # look-up).
            remote_bin = "./armsim"
        ray.init(address=args.address, runtime_env=runtime_env,
                 include_dashboard=False, log_to_driver=False)
        try:
            refs = {k: task.remote(k, str(remote_bin), str(remote_study)) for k in range(n)}
            rows, header = {}, None
            for k, ref in refs.items():
                h, row = ray.get(ref)
                if header is not None and h != header:
                    sys.exit(f"sweep_ray: point {k}: another header ({h!r} vs {header!r})")
                header = h
                # Keyed by the point: a retried task's row replaces, never adds.
                rows[k] = row
        finally:
            ray.shutdown()
    args.out.mkdir(parents=True, exist_ok=True)
    text = "".join(line + "\n" for line in [header] + [rows[k] for k in sorted(rows)])
    write_atomic(args.out / "sweep.csv", text)
    failed = sum(1 for k in rows if not _complete(header, rows[k]))
    print(f"{study.name}: {n} points on Ray, {failed} failed; wrote {args.out / 'sweep.csv'}")


def _complete(header, row):
    """The row's `complete` field (its error, the last field, may hold commas)."""
    i = header.split(",").index("complete")
    return row.split(",", i + 1)[i] == "true"


if __name__ == "__main__":
    main()
