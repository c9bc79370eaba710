#!/usr/bin/env bash
# The main job: set up, build the controller FMU and armsim, and run Table 3's
# simulation 27 closed loop: the FE arm with Table 3's deformable lower arm (gravity
# on at t = 0) as FMI 2.0 master of dist/NeuromuscularController.fmu, macro step 1 ms;
# 2–6 minutes on 2 cores, by the machine.
# Results: results/sim27/{timeseries.csv,summary.json,plot.png,mesh/mesh.pvd}
# Extra arguments go to `armsim run 27` (e.g. --lower-arm rigid, --gains 20,10,1).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
bash scripts/build_fmu.sh >/dev/null
target_dir=${CARGO_TARGET_DIR:-target}
echo "run.sh: cargo build --release --locked -p solver --bin armsim" >&2
cargo build --release --locked -p solver --bin armsim
"$target_dir/release/armsim" run 27 --fmu dist/NeuromuscularController.fmu --out results "$@"
echo "results: results/sim27/timeseries.csv, results/sim27/summary.json; plot: results/sim27/plot.png"
if [ -f results/sim27/mesh/mesh.pvd ]; then
  echo "mesh: results/sim27/mesh/mesh.pvd (open it in ParaView)"
fi
# The closed loop carries an elbow damper the paper's model does not have: say so.
damper=$(sed -n 's/^ *"elbow_damper": "\(.*\)",\{0,1\}$/\1/p' results/sim27/summary.json)
if [ -n "$damper" ] && [ "$damper" != none ]; then
  echo "note: this run has an $damper; it stands in for damping the model lacks, on the rigid and the deformable arm (docs/closed-loop.md §3)"
else
  echo "note: this run has no elbow damper (the paper's model as it is)"
fi
