"""armsim with an FMU that fails: fmi2Discard, fmi2Fatal, a hang, NaN outputs.

The FMU is tests/python/fmus/misbehaving.py, built here with pythonfmu: the
controller's interface with constant outputs (flexor 0.03, extensor 0.05) until
the fault chosen by its parameters `fault` and `fault_time`, or by
ARMSIM_TEST_FAULT for commands without `--set`. Two commands couple FMUs:

* `armsim simulate` (the FMU alone): exit 1, one line naming the FMU file, the
  communication point, the function and the status (or the variable), and no
  output file (it is written atomically, only on success);
* `armsim run 32 --fmu` (the closed loop with the FE arm): exit 1, one line naming
  the FMU, the time and the failure, and the history up to the fault written in
  full, marked `"complete": false`, equal to the first rows of a run with the same
  FMU and no fault (the outputs are the same until the fault, and the FE arm is
  deterministic: the independent expectation).

What pythonfmu 0.7.0's exported library returns (observed; its C++ source is not
in the wheel): a `do_step` that returns False gives fmi2Discard, one that raises
gives fmi2Fatal. It has no fmi2Error from fmi2DoStep and no asynchronous steps
(fmi2Pending): those two are tested in Rust with a fake FMU
(solver/src/cosim/fmi/fake.rs).

The hang is a `time.sleep(3600)` inside fmi2DoStep, run with `--fmu-timeout 2`: armsim
gives up after 2 s, writes what it has, and ends (the thread in the FMU cannot be
stopped; the process ends with _exit, so no exit handler waits for it).
"""
import csv
import json
import os
import subprocess
import sys
import time

import pytest

# The environment of an embedded pythonfmu interpreter (LD_PRELOAD, PYTHONHOME,
# PYTHONPATH: the docstring of that file says why); the `armsim` fixture (the
# binary) is conftest.py's.
from test_armsim_simulate import FMUS, _embedded_python_env

SOURCE = FMUS / "misbehaving.py"
FAULT_TIME = 0.05
STOP = 0.1
TIMEOUT_S = 2
# fault parameter values (misbehaving.py KINDS)
FAULTS = {"discard": 1, "hang": 2, "nan": 3, "raise": 4}


@pytest.fixture(scope="session")
def misbehaving_fmu(tmp_path_factory):
    dest = tmp_path_factory.mktemp("misbehaving")
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(SOURCE), "-d", str(dest)],
                          capture_output=True, text=True, timeout=120)
    fmu = dest / "Misbehaving.fmu"
    assert proc.returncode == 0 and fmu.is_file(), f"pythonfmu build failed:\n{proc.stdout}\n{proc.stderr}"
    return fmu


def _env(fault=None):
    env = _embedded_python_env()
    env.pop("ARMSIM_TEST_FAULT", None)
    if fault is not None:
        env["ARMSIM_TEST_FAULT"] = f"{fault}@{FAULT_TIME}"
    return env


def _one_line(proc):
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armsim: "), f"not one 'armsim: ...' line:\n{proc.stderr}"
    return lines[0]


def _leftovers(folder):
    return [p.name for p in folder.iterdir() if p.name.startswith(".armsim-")]


def _rows(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


# --------------------------------------------------------------------------- armsim simulate

def _simulate(armsim, fmu, out, *extra, env):
    args = [str(armsim), "simulate", str(fmu), "--stop", repr(STOP), "--step", "0.01", "--out", str(out), *extra]
    started = time.monotonic()
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, env=env, cwd=out.parent)
    return proc, time.monotonic() - started


def test_simulate_without_a_fault_gives_the_constant_outputs(armsim, misbehaving_fmu, tmp_path):
    """The control: the same FMU, no fault, runs to the end (so the failures below are
    the faults' doing)."""
    out = tmp_path / "out.csv"
    proc, _ = _simulate(armsim, misbehaving_fmu, out, env=_env())
    assert proc.returncode == 0, proc.stderr
    header, rows = _rows(out)
    assert header[:3] == ["time", "flexor_activation", "extensor_activation"]
    assert len(rows) == 11  # t = 0, 0.01, ..., 0.1
    assert all(float(r[1]) == 0.03 and float(r[2]) == 0.05 for r in rows)


@pytest.mark.parametrize("fault, needle", [
    ("discard", 'fmi2DoStep of instance "Misbehaving" returned fmi2Discard'),
    ("raise", 'fmi2DoStep of instance "Misbehaving" returned fmi2Fatal'),
    # The outputs become NaN during the step from 0.05: read at its end, 0.06.
    ("nan", 'at t = 0.06 s: output "flexor_activation" is NaN (read by fmi2GetReal)'),
])
def test_simulate_stops_on_a_failing_step_and_writes_nothing(armsim, misbehaving_fmu, tmp_path, fault, needle):
    out = tmp_path / "out.csv"
    # Through the FMU's parameters this time (`--set`), not the environment.
    proc, _ = _simulate(armsim, misbehaving_fmu, out, "--set", f"fault={FAULTS[fault]}",
                        "--set", f"fault_time={FAULT_TIME}", env=_env())
    assert proc.returncode == 1, proc.stderr
    line = _one_line(proc)
    assert f"{misbehaving_fmu.name}: at t = " in line, line
    if fault != "nan":
        assert f"at t = {FAULT_TIME} s" in line, line
    assert needle in line, line
    assert not out.exists() and _leftovers(tmp_path) == []


def test_simulate_gives_up_on_a_hung_step_after_the_timeout(armsim, misbehaving_fmu, tmp_path):
    out = tmp_path / "out.csv"
    proc, wall = _simulate(armsim, misbehaving_fmu, out, "--fmu-timeout", str(TIMEOUT_S), env=_env("hang"))
    assert proc.returncode == 1, proc.stderr
    line = _one_line(proc)
    assert f"at t = {FAULT_TIME} s: fmi2DoStep of instance \"Misbehaving\" did not return within {TIMEOUT_S} s" \
        in line, line
    # The limit, not the FMU's hour (and the process did end, with the thread stuck).
    assert TIMEOUT_S <= wall < 30, wall
    assert not out.exists() and _leftovers(tmp_path) == []


def test_fmu_timeout_is_checked(armsim, misbehaving_fmu, tmp_path):
    proc, _ = _simulate(armsim, misbehaving_fmu, tmp_path / "out.csv", "--fmu-timeout", "0", env=_env())
    assert proc.returncode == 1
    assert "--fmu-timeout 0: must be a number of seconds > 0" in _one_line(proc)


# --------------------------------------------------------------------------- armsim run --fmu (the closed loop)

def _run32(armsim, fmu, out, fault):
    args = [str(armsim), "run", "32", "--fmu", str(fmu), "--stop", repr(STOP), "--fmu-timeout", str(TIMEOUT_S),
            "--out", str(out)]
    started = time.monotonic()
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, env=_env(fault), cwd=out.parent)
    return proc, time.monotonic() - started


@pytest.fixture(scope="session")
def unfaulted_run(armsim, misbehaving_fmu, tmp_path_factory):
    out = tmp_path_factory.mktemp("unfaulted") / "results"
    proc, _ = _run32(armsim, misbehaving_fmu, out, None)
    assert proc.returncode == 0, proc.stderr
    return _rows(out / "sim32" / "timeseries.csv")


@pytest.mark.parametrize("fault, needle, failed_at", [
    ("discard", 'fmi2DoStep of instance "armsim-controller" returned fmi2Discard', FAULT_TIME),
    ("raise", 'fmi2DoStep of instance "armsim-controller" returned fmi2Fatal', FAULT_TIME),
    # Read after the step from 0.05, at 0.051 (1 ms macro steps).
    ("nan", "fmi2GetReal gave output flexor_activation = NaN", 0.051),
    ("hang", f'fmi2DoStep of instance "armsim-controller" did not return within {TIMEOUT_S} s', FAULT_TIME),
])
def test_closed_loop_keeps_the_history_up_to_the_fault(armsim, misbehaving_fmu, unfaulted_run, tmp_path,
                                                       fault, needle, failed_at):
    out = tmp_path / "results"
    proc, wall = _run32(armsim, misbehaving_fmu, out, fault)
    assert proc.returncode == 1, proc.stderr
    line = _one_line(proc)
    assert f"controller (fmu {misbehaving_fmu}) at t = " in line and needle in line, line
    assert '(summary.json: "complete": false)' in line, line
    if fault == "hang":
        assert TIMEOUT_S <= wall < 30, wall
    sim = out / "sim32"
    summary = json.loads((sim / "summary.json").read_text())
    assert summary["complete"] is False
    assert summary["stopped_at_s"] == pytest.approx(failed_at, abs=1e-12)
    assert needle in summary["stopped_by"]
    # The samples at t = 0 and after each of the 50 macro steps to 0.05: the same as
    # the run without a fault, field for field (its outputs are the same until then).
    header, rows = _rows(sim / "timeseries.csv")
    ref_header, ref_rows = unfaulted_run
    assert header == ref_header
    assert summary["macro_steps"] == 50 and len(rows) == 51
    assert rows == ref_rows[:51]
    # The plot is whole (ends with its IEND chunk), and nothing half-written is left.
    assert (sim / "plot.png").read_bytes()[-12:] == b"\0\0\0\0IEND\xae\x42\x60\x82"
    assert _leftovers(sim) == []
