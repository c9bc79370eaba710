#!/usr/bin/env bash
# The one test command: installs what is missing, then runs every test.
#   0. formatting, lints, and the arm data against its derivation
#   1. Rust unit, property and integration tests of the whole workspace (release: the FE tests are dynamic runs)
#   2. builds dist/NeuromuscularController.fmu
#   3. tests/python: FMPy validates and drives the packaged FMU, independently of our own code
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh

echo "== rustfmt, clippy"
cargo fmt --all --check
cargo clippy --workspace --all-targets --release --locked -- -D warnings

echo "== arm data up to date with its derivation (scripts/arm_derive_geometry.py)"
.venv/bin/python scripts/arm_derive_geometry.py --check

echo "== cargo test (workspace, release)"
cargo test --workspace --release --locked

echo "== build the FMU"
bash scripts/build_fmu.sh

echo "== pytest (FMPy)"
.venv/bin/python -m pytest -q tests/python
