#!/usr/bin/env bash
# Times the FMU from a C host: fmi2SetReal (2 inputs) + fmi2DoStep (1 ms) + fmi2GetReal
# (6 outputs) per communication step, 10^6 steps, best of 5 (docs/benchmarks.md).
#
#   scripts/bench_fmu_c_host.sh [LIBRARY.so] [steps] [runs]
#
# Default library: the one packed in dist/NeuromuscularController.fmu (build it with
# scripts/build_fmu.sh), unpacked to a temporary directory. Needs gcc, and a Python 3
# (the project's .venv if present, else python3; only its zipfile module) to unpack.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

if [ $# -ge 1 ] && [ -n "$1" ]; then
  lib=$1
else
  fmu=$root/dist/NeuromuscularController.fmu
  [ -f "$fmu" ] || { echo "bench_fmu_c_host.sh: $fmu not found: run scripts/build_fmu.sh" >&2; exit 1; }
  if [ -x "$root/.venv/bin/python" ]; then python=$root/.venv/bin/python; else python=python3; fi
  "$python" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extract("binaries/linux64/NeuromuscularController.so", sys.argv[2])' "$fmu" "$tmp"
  lib=$tmp/binaries/linux64/NeuromuscularController.so
fi
guid=$(sed -n 's/.*guid="\([^"]*\)".*/\1/p' "$root/modelDescription/modelDescription.xml" | head -1)

gcc -O2 -std=c11 -Wall -Wextra -Werror -o "$tmp/fmu_step_host" \
  "$root/fmu/benches/c_host/fmu_step_host.c" -ldl -lm
"$tmp/fmu_step_host" "$lib" "$guid" "${2:-1000000}" "${3:-5}"
