#!/usr/bin/env bash
# The main job: set up, build the controller FMU, and run a closed-loop simulation with it.
# Until the FE arm becomes the FMI master (issue 5), the plant is the 1-DOF forearm of
# scripts/forearm_1dof.py under gravity, stepped by FMPy through the packaged FMU.
# Results: results/closed_loop/{timeseries.csv,summary.json,plot.png}
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
bash scripts/build_fmu.sh >/dev/null
.venv/bin/python scripts/forearm_1dof.py --fmu dist/NeuromuscularController.fmu --out results/closed_loop "$@"
