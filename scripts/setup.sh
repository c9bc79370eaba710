#!/usr/bin/env bash
# Installs what building and testing need, idempotently:
#   - libclang (bindgen, used by the fmi-sys crate to read the official FMI 2.0 headers)
#   - the shared libpython of a Debian system python3 (pythonfmu's FMUs in the tests), if missing
#   - .venv with FMPy, pytest, pythonfmu, numpy, matplotlib and meshio (tests/python/requirements.txt)
# Sourced by scripts/test.sh and scripts/run.sh; safe to run on its own.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

need_apt=()
# bindgen dlopens libclang.so at build time; libclang-dev provides the unversioned name.
if ! ls /usr/lib/llvm-*/lib/libclang.so >/dev/null 2>&1 && ! ldconfig -p 2>/dev/null | grep -q 'libclang\.so '; then
  need_apt+=(libclang-dev)
fi
# pythonfmu's FMUs (tests/python/test_armsim_simulate.py) need the interpreter's shared libpython, which
# the tests preload into armsim; Debian ships it apart from the interpreter, as libpython3.X.
py=python3
[ -x .venv/bin/python ] && py=.venv/bin/python
pyinfo=$("$py" -c 'import os, sys, sysconfig as s; print(os.path.join(s.get_config_var("LIBDIR") or "", s.get_config_var("INSTSONAME") or ""), sys.base_prefix, "%d.%d" % sys.version_info[:2])' 2>/dev/null || true)
read -r pylib pyprefix pyver <<<"$pyinfo" || true
if [ -n "${pylib:-}" ] && [ ! -f "$pylib" ] && [ "${pyprefix:-}" = /usr ]; then
  need_apt+=("libpython$pyver")
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${need_apt[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
stamp=.venv/.requirements-installed
if [ ! -f "$stamp" ] || [ tests/python/requirements.txt -nt "$stamp" ]; then
  echo "setup: installing Python packages (tests/python/requirements.txt)"
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null
  .venv/bin/python -m pip install -q -r tests/python/requirements.txt
  cp tests/python/requirements.txt "$stamp"
fi
