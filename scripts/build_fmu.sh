#!/usr/bin/env bash
# Builds the controller FMU: dist/NeuromuscularController.fmu (FMI 2.0 co-simulation).
#
#   scripts/build_fmu.sh            # release build of fmu/, then package
#
# Contents of the .fmu (a zip):
#   modelDescription.xml                          copied from modelDescription/
#   binaries/linux64/NeuromuscularController.so   cargo build --release -p neuromuscular-controller-fmu
#   documentation/index.html                      generated from the XML by fmu/packaging/make_documentation.py
#
# Honours CARGO_TARGET_DIR (default: the workspace's target/). Needs cargo and a Python 3
# (the project's .venv if present, else python3); installs nothing. The archive is built
# in a temporary directory and moved into place, so dist/ never holds a half-written FMU.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
model_identifier=NeuromuscularController
target_dir=${CARGO_TARGET_DIR:-$root/target}
case "$target_dir" in /*) ;; *) target_dir=$root/$target_dir ;; esac
export CARGO_TARGET_DIR=$target_dir

if [ -x "$root/.venv/bin/python" ]; then python=$root/.venv/bin/python; else python=python3; fi
command -v "$python" >/dev/null || { echo "build_fmu.sh: no Python 3 found (need .venv/bin/python or python3)" >&2; exit 1; }

case "$(uname -s)-$(uname -m)" in
  Linux-x86_64) platform=linux64; ext=so ;;
  Linux-i?86) platform=linux32; ext=so ;;
  Darwin-*) platform=darwin64; ext=dylib ;;
  *) echo "build_fmu.sh: unsupported platform $(uname -s)-$(uname -m)" >&2; exit 1 ;;
esac

echo "build_fmu.sh: cargo build --release -p neuromuscular-controller-fmu (target dir $target_dir)" >&2
cargo build --release -p neuromuscular-controller-fmu --manifest-path "$root/Cargo.toml" >&2

lib="$target_dir/release/lib$model_identifier.$ext"
[ -f "$lib" ] || { echo "build_fmu.sh: $lib not found after the build" >&2; exit 1; }

tmp=$(mktemp -d)
partial="$root/dist/.$model_identifier.fmu.partial.$$"
trap 'rm -rf "$tmp" "$partial"' EXIT
stage=$tmp/fmu
mkdir -p "$stage/binaries/$platform" "$stage/documentation"
cp "$root/modelDescription/modelDescription.xml" "$stage/modelDescription.xml"
cp "$lib" "$stage/binaries/$platform/$model_identifier.$ext"
# The release profile keeps line tables for profiling (Cargo.toml); the shipped copy
# does not need them (5 MB -> well under 1 MB). Symbols stay, for readable backtraces.
if [ "$ext" = so ] && command -v strip >/dev/null; then strip --strip-debug "$stage/binaries/$platform/$model_identifier.$ext"; fi
"$python" "$root/fmu/packaging/make_documentation.py" "$stage/modelDescription.xml" "$stage/documentation/index.html"

mkdir -p "$root/dist"
"$python" - "$stage" "$partial" <<'PY'
import os, sys, zipfile
stage, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
    for folder, _, files in sorted(os.walk(stage)):
        for name in sorted(files):
            path = os.path.join(folder, name)
            z.write(path, os.path.relpath(path, stage))
PY
mv -f "$partial" "$root/dist/$model_identifier.fmu"
echo "$root/dist/$model_identifier.fmu"
