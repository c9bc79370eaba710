#!/usr/bin/env python3
"""Our rigid closed loop against MuJoCo, in one run on one machine.

MuJoCo's myoElbow (MyoSuite's `myoelbow_1dof6muscles.xml`: one hinge, six muscles,
at its own 2 ms step) with every control at 0.05, 2 s simulated, best of 9; and
`armsim run 32` (the rigid arm, the controller through the packaged FMU at 1 ms,
2 s), best of 9 by its summary's `wall_time_s`, with each integrator: `--integrator
reduced` (the elbow angle as the one coordinate) and `--integrator fe` (the FE
engine). The three are timed in turn, round after round. Prints the real-time
factors and the ratios to MuJoCo's. Installs `mujoco` and `myo-sim` (pinned) into the repository's .venv
when they are missing; builds nothing: run `scripts/build_fmu.sh` and
`cargo build --release -p solver --bin armsim` first (scripts/run.sh does both).

    .venv/bin/python scripts/bench_vs_mujoco.py [--repeat 5] [--armsim PATH] [--fmu PATH]

A benchmark, not a test: the figures go in docs/benchmarks.md with the machine.
"""

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# What the figures in docs/benchmarks.md were measured with.
PINNED = ["mujoco==3.17.0", "myo-sim==0.2.4"]
SIMULATED_S = 2.0
CONTROL = 0.05


def ensure_mujoco():
    try:
        return importlib.import_module("mujoco"), importlib.import_module("myo_sim")
    except ImportError:
        print(f"installing {' '.join(PINNED)} into {sys.prefix} ...", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", *PINNED], check=True)
        importlib.invalidate_caches()
        return importlib.import_module("mujoco"), importlib.import_module("myo_sim")


def mujoco_factor(repeat: int):
    mujoco, myo_sim = ensure_mujoco()
    xml = Path(myo_sim.__file__).parent / "models/legacy/elbow/myoelbow_1dof6muscles.xml"
    if not xml.exists():
        sys.exit(f"bench_vs_mujoco: {xml}: not in this myo-sim")
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    steps = int(round(SIMULATED_S / model.opt.timestep))
    best = float("inf")
    for _ in range(repeat):
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = CONTROL
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        best = min(best, time.perf_counter() - start)
    return {"version": mujoco.__version__, "timestep_s": model.opt.timestep, "steps": steps,
            "muscles": model.nu, "wall_s": best, "real_time_factor": SIMULATED_S / best}


def armsim_factor(repeat: int, armsim: str, fmu: str, integrator: str):
    for path, what in [(armsim, "armsim (cargo build --release -p solver --bin armsim)"),
                       (fmu, "the FMU (scripts/build_fmu.sh)")]:
        if not Path(path).exists():
            sys.exit(f"bench_vs_mujoco: {path}: not found; build {what} first")
    best = None
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeat):
            p = subprocess.run([armsim, "run", "32", "--fmu", fmu, "--out", out,
                                "--integrator", integrator], capture_output=True, text=True)
            if p.returncode != 0:
                sys.exit(f"bench_vs_mujoco: armsim run 32 --integrator {integrator} failed: "
                         f"{p.stderr.strip()}")
            summary = json.loads((Path(out) / "sim32" / "summary.json").read_text())
            if best is None or summary["wall_time_s"] < best["wall_time_s"]:
                best = summary
    return {"integrator": integrator, "wall_s": best["wall_time_s"],
            "steps": best.get("fe_steps"), "real_time_factor": SIMULATED_S / best["wall_time_s"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--armsim", default=str(ROOT / "target/release/armsim"))
    ap.add_argument("--fmu", default=str(ROOT / "dist/NeuromuscularController.fmu"))
    args = ap.parse_args()
    if args.repeat < 1:
        print(f"bench_vs_mujoco: --repeat {args.repeat}: must be at least 1", file=sys.stderr)
        return 1
    # Interleaved, one of each per round, so that a slow spell of the machine
    # (a shared host) falls on all three alike; the best of each over the rounds.
    mj, reduced, fe = None, None, None
    for _ in range(args.repeat):
        m = mujoco_factor(1)
        r = armsim_factor(1, args.armsim, args.fmu, "reduced")
        f = armsim_factor(1, args.armsim, args.fmu, "fe")
        mj = m if mj is None or m["wall_s"] < mj["wall_s"] else mj
        reduced = r if reduced is None or r["wall_s"] < reduced["wall_s"] else reduced
        fe = f if fe is None or f["wall_s"] < fe["wall_s"] else fe
    ours = [reduced, fe]
    print(f"MuJoCo {mj['version']} myoElbow (1 DOF, {mj['muscles']} muscles, Δt = {mj['timestep_s'] * 1e3:g} ms, "
          f"{mj['steps']} steps): {mj['wall_s'] * 1e3:.2f} ms for {SIMULATED_S:g} s → {mj['real_time_factor']:.0f}× real time")
    for o in ours:
        print(f"armsim run 32 --integrator {o['integrator']} (rigid arm, 12 muscles, FMU at 1 ms, "
              f"{o['steps']} steps): {o['wall_s'] * 1e3:.2f} ms for {SIMULATED_S:g} s → "
              f"{o['real_time_factor']:.0f}× real time, {o['real_time_factor'] / mj['real_time_factor']:.3f}× MuJoCo's")
    print(json.dumps({"mujoco": mj, "armsim": ours,
                      "ratios": {o["integrator"]: o["real_time_factor"] / mj["real_time_factor"] for o in ours},
                      "cpus": os.cpu_count(), "load_average": os.getloadavg()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
