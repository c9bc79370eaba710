"""`armsim simulate`, the stand-alone FMI 2.0 co-simulation runner, against FMPy.

`armsim simulate FILE.fmu --stop T --step H [--start T0] [--input in.csv]
[--set name=value]... --out out.csv` aims at the co-simulation semantics of FMPy
0.3.32's `simulate_fmu`, row by row. Three groups of tests:

1. A third-party FMU, built in the test session with pythonfmu from
   tests/python/fmus/first_order_lag.py: a first-order lag y' = (u - y)/T that the
   slave integrates exactly over each step. FMPy validates it and its step response
   is compared with the analytic 1 - exp(-t/T), the independent reference; then
   armsim and FMPy run it with the same input table, parameter and grid, and their
   outputs must agree row by row.
2. Our dist/NeuromuscularController.fmu with an input table for both inputs and
   non-default gains, through armsim and FMPy: all six outputs row by row.
3. Errors through the CLI: exit code != 0, an `armsim: ...` line naming the
   problem, no output file.

How the pythonfmu FMU runs inside armsim
----------------------------------------
pythonfmu's exported library (binaries/linux64/<model>.so) embeds CPython but is
not linked against libpython: it has undefined `Py*` symbols and no DT_NEEDED
entry for libpython, because it expects to be loaded into a process that already
has a Python. It calls `Py_Initialize()` itself when `Py_IsInitialized()` is false,
prepends the FMU's `resources/` directory (from fmi2Instantiate's
fmuResourceLocation) to `sys.path` and imports the model module named in
`resources/slavemodule.txt`. `pythonfmu build` copies pythonfmu's own .py files into
`resources/pythonfmu/`, so the embedded interpreter finds pythonfmu there, not in a
site-packages directory. What a non-Python host such as armsim must provide:

- LD_PRELOAD = the shared libpython of the interpreter running these tests
  (sysconfig LIBDIR + INSTSONAME, else LDLIBRARY). Without it, armsim's dlopen of
  the FMU fails with `undefined symbol: _Py_NoneStruct`. Preloaded objects are in
  the global symbol scope, so the FMU's `Py*` references resolve against them even
  though armsim opens the FMU with RTLD_LOCAL.
- PYTHONHOME = sys.base_prefix (:sys.base_exec_prefix), where the standard library
  of that libpython lives (a venv has none of its own). `Py_Initialize` in a host
  that is not python derives its prefix from the program name "python3" searched
  on PATH: with /usr/bin first it picks the system Python's prefix (on the
  machine this was written on, a 3.11.2 stdlib under a 3.11.7 libpython) and
  fmi2Instantiate fails; with no python3 on PATH it falls back to the compiled-in
  prefix. PYTHONHOME removes that dependence on PATH.
- PYTHONPATH = the venv's site-packages (prepended to any existing PYTHONPATH), so
  a model may import what the venv has (this one needs only `math`; pythonfmu
  itself comes first from `resources/`, which the slave puts at sys.path[0]).
- PYTHONDONTWRITEBYTECODE=1: nothing is written into the extracted FMU.

Inside this pytest process FMPy loads the same library in-process, where the
interpreter's `Py*` symbols are already in the global scope (the venv's python is
linked against libpython, a DT_NEEDED dependency of the executable; a static
build exports them from the executable). `_python_symbols_global()` checks that
through `dlopen(NULL)` and only falls back to `ctypes.CDLL(libpython,
RTLD_GLOBAL)` when they are not visible; on our machines it is not needed.

Finding armsim: $ARMSIM if set, else `cargo build --release -p solver --bin armsim`
(a no-op after scripts/test.sh's `cargo test --workspace --release`) and
$CARGO_TARGET_DIR/release/armsim (default <repo>/target).
"""
import csv
import ctypes
import math
import os
import pathlib
import random
import re
import subprocess
import sys
import sysconfig
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from helpers import FMU_PATH, GUID, OUTPUTS, ROOT, START, THETA0

FMUS = pathlib.Path(__file__).resolve().parent / "fmus"
LAG_SOURCE = FMUS / "first_order_lag.py"
LAG_T = 0.25  # the time constant set by --set / start_values (the FMU's default is 0.1)

# Row-by-row agreement of armsim and FMPy. Both drive the same FMU binary, so the
# outputs can differ only through the input values handed to fmi2SetReal (the
# linear interpolation of the table) and the communication points. First check:
# 1e-12 (absolute, plus 1e-12 relative for the N.m-sized moment demand). An
# equivalent but differently rounded formula would differ by a few ulps of the input,
# which the (contracting) lag and the controller's linear filters carry into the
# outputs as a few ulps too, far inside 1e-12; any semantic slip (an input applied
# one step late or at the end of a step, a wrong hold, a parameter not set, a
# missing row) changes the outputs by 1e-3 or more here. Second check: bit-identical.
# armsim is meant to do FMPy's arithmetic (t_n = t0 + n*h; v = w0*v0 + (1 - w0)*v1
# with w0 = (t1 - t)/(t1 - t0)) and does, so any difference at all, even below
# 1e-12 (e.g. a time grid accumulated as t += h), is reported as a drift from FMPy.
RTOL = 1e-12
ATOL = 1e-12


# --------------------------------------------------------------------------- helpers

def _libpython():
    """The shared libpython of this interpreter, or a clear failure. (Debian's python3
    is a static executable but ships the same libpython, package libpython3.X, which
    scripts/setup.sh installs; a --disable-shared build has none.)"""
    libdir = pathlib.Path(sysconfig.get_config_var("LIBDIR") or "")
    names = [n for n in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY"))
             if n and ".so" in n]
    for name in names:
        if (libdir / name).is_file():
            return libdir / name
    pytest.fail(f"no shared libpython for {sys.executable}: none of {names or ['libpython*.so']} in LIBDIR "
                f"{libdir} (Debian: apt-get install libpython{sys.version_info[0]}.{sys.version_info[1]}; "
                "a Python built without --enable-shared cannot run pythonfmu FMUs outside Python)")


def _python_symbols_global():
    """Whether the interpreter's C API is in this process's global symbol scope
    (what pythonfmu's library resolves its undefined Py* symbols against)."""
    return hasattr(ctypes.CDLL(None), "Py_IsInitialized")


def _embedded_python_env():
    """The environment for an armsim process that loads a pythonfmu FMU (see the
    module docstring for why each variable)."""
    env = dict(os.environ)
    env["LD_PRELOAD"] = os.pathsep.join(p for p in (str(_libpython()), env.get("LD_PRELOAD")) if p)
    home = sys.base_prefix
    if sys.base_exec_prefix != sys.base_prefix:
        home += os.pathsep + sys.base_exec_prefix
    env["PYTHONHOME"] = home
    paths = sysconfig.get_paths()
    site = list(dict.fromkeys([paths["purelib"], paths["platlib"]]))
    env["PYTHONPATH"] = os.pathsep.join(site + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _run(armsim, fmu, out, *, stop, step, start=None, input_csv=None, sets=(), env=None):
    args = [str(armsim), "simulate", str(fmu), "--stop", repr(stop), "--step", repr(step)]
    if start is not None:
        args += ["--start", repr(start)]
    if input_csv is not None:
        args += ["--input", str(input_csv)]
    for name, value in sets:
        args += ["--set", f"{name}={value!r}" if isinstance(value, float) else f"{name}={value}"]
    args += ["--out", str(out)]
    return subprocess.run(args, capture_output=True, text=True, timeout=120, env=env, cwd=out.parent)


def _simulate_ok(armsim, fmu, out, **kwargs):
    """Runs armsim, which must succeed; returns (header, rows as a float array)."""
    proc = _run(armsim, fmu, out, **kwargs)
    assert proc.returncode == 0, f"armsim simulate failed ({proc.returncode}):\n{proc.stderr}"
    assert out.is_file(), f"armsim exited 0 but wrote no {out}"
    return _read_csv(out)


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], [r for r in rows[1:] if r]
    # float() of the printed text: a full-precision (round-trip) number gives back the double.
    return header, np.array([[float(x) for x in r] for r in body], dtype=np.float64)


def _write_input_csv(path, table):
    """Writes a structured numpy array as `time,<names>` with round-trip precision."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(table.dtype.names)
        for row in table:
            w.writerow([repr(float(x)) for x in row])
    return path


def _assert_rows_match(header, rows, res, names):
    """armsim's CSV (header, rows) against FMPy's result array, row by row."""
    assert header == ["time"] + names, header
    assert rows.shape == (len(res), len(names) + 1), (rows.shape, len(res))
    np.testing.assert_allclose(rows[:, 0], res["time"], rtol=0, atol=ATOL, err_msg="time column")
    for j, name in enumerate(names, start=1):
        np.testing.assert_allclose(rows[:, j], res[name], rtol=RTOL, atol=ATOL, err_msg=name)
    # Within the tolerance, and in fact the same doubles (see RTOL): armsim does FMPy's
    # arithmetic, so a difference in the last bits means its time grid or interpolation
    # formula drifted from FMPy's.
    for j, name in enumerate(["time"] + names):
        ref = res[name]
        assert np.array_equal(rows[:, j], ref), (
            f"{name}: agrees to {np.abs(rows[:, j] - ref).max():.3g} but is not bit-identical to FMPy "
            "(t_n = t0 + n*h, v = w0*v0 + (1 - w0)*v1)")


def _expect_failure(proc, out, *needles):
    """An error run: exit != 0, stderr one line `armsim: ...` naming one of `needles`
    (case-insensitive), no output file."""
    assert proc.returncode != 0, f"armsim succeeded:\n{proc.stdout}\n{proc.stderr}"
    assert not out.exists(), f"{out} was created by a failing run"
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armsim: "), f"not one 'armsim: ...' line:\n{proc.stderr}"
    assert any(n.lower() in lines[0].lower() for n in needles), f"stderr names none of {needles}:\n{proc.stderr}"


def _repack(src, dst, edit_xml):
    """Copies the FMU archive `src` to `dst`, modelDescription.xml passed through `edit_xml`."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit_xml(data.decode("utf-8")).encode("utf-8")
            zout.writestr(item, data)
    return dst


# --------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="session")
def controller_fmu():
    """dist/NeuromuscularController.fmu as packaged (not rebuilt here)."""
    if not FMU_PATH.is_file():
        pytest.fail(f"{FMU_PATH} is missing: run `bash scripts/build_fmu.sh` first")
    return FMU_PATH


@pytest.fixture(scope="session")
def lag_fmu(tmp_path_factory):
    """FirstOrderLag.fmu, built once per session by `pythonfmu build -f first_order_lag.py`."""
    dest = tmp_path_factory.mktemp("pythonfmu")
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(LAG_SOURCE), "-d", str(dest)],
                          capture_output=True, text=True, timeout=120)
    fmu = dest / "FirstOrderLag.fmu"
    assert proc.returncode == 0 and fmu.is_file(), f"pythonfmu build failed:\n{proc.stdout}\n{proc.stderr}"
    # FMPy loads the slave in this process: the interpreter's C API must be global.
    if not _python_symbols_global():
        ctypes.CDLL(str(_libpython()), mode=os.RTLD_GLOBAL)
    assert _python_symbols_global()
    return fmu


@pytest.fixture(scope="session")
def lag_env():
    return _embedded_python_env()


# --------------------------------------------------------------------------- 1. the pythonfmu lag

def _step_input(stop):
    """u = 1 from t = 0 on (held after the last point)."""
    return np.array([(0.0, 1.0), (stop, 1.0)], dtype=[("time", np.float64), ("u", np.float64)])


def _lag_table():
    """u: 0, a step to 1 at t = 0.1 (on the grid), a ramp to -0.5 over [0.3, 0.5],
    held after the table ends at 0.5 (the runs go to 0.6)."""
    pts = [(0.0, 0.0), (0.1, 0.0), (0.1, 1.0), (0.3, 1.0), (0.5, -0.5)]
    return np.array(pts, dtype=[("time", np.float64), ("u", np.float64)])


def test_lag_fmu_is_valid_and_exact_in_fmpy(lag_fmu):
    """The independent reference: FMPy finds nothing to object to, and the FMU's
    step response is 1 - exp(-t/T) at every communication point."""
    assert validate_fmu(str(lag_fmu)) == []
    md = read_model_description(str(lag_fmu))
    assert [v.name for v in md.modelVariables if v.causality == "output"] == ["y"]
    stop, h = 1.0, 0.01
    res = simulate_fmu(str(lag_fmu), start_time=0.0, stop_time=stop, output_interval=h,
                       input=_step_input(stop), start_values={"T": LAG_T}, output=["y"])
    assert len(res) == 101
    np.testing.assert_allclose(res["time"], np.arange(101) * h, rtol=0, atol=1e-12)
    # Exact update per step: only rounding separates it from the analytic response.
    np.testing.assert_allclose(res["y"], 1.0 - np.exp(-res["time"] / LAG_T), rtol=0, atol=1e-12)
    assert res["y"][-1] > 0.98  # and it does move


def test_lag_step_response_through_armsim(armsim, lag_fmu, lag_env, tmp_path):
    """armsim runs the pythonfmu FMU (LD_PRELOAD/PYTHONHOME, see the module docstring):
    analytic step response, and FMPy row by row."""
    stop, h = 1.0, 0.01
    table = _step_input(stop)
    header, rows = _simulate_ok(armsim, lag_fmu, tmp_path / "out.csv", stop=stop, step=h,
                                input_csv=_write_input_csv(tmp_path / "in.csv", table),
                                sets=[("T", LAG_T)], env=lag_env)
    assert header == ["time", "y"]
    np.testing.assert_allclose(rows[:, 1], 1.0 - np.exp(-rows[:, 0] / LAG_T), rtol=0, atol=1e-12)
    res = simulate_fmu(str(lag_fmu), start_time=0.0, stop_time=stop, output_interval=h, input=table,
                       start_values={"T": LAG_T}, output=["y"])
    _assert_rows_match(header, rows, res, ["y"])


@pytest.mark.parametrize("start", [0.0, 0.05])
def test_lag_input_table_matches_fmpy(armsim, lag_fmu, lag_env, tmp_path, start):
    """Step (an input event on the grid: the value after it applies from that point),
    interpolated ramp, hold after the table; also from a start time inside the table."""
    stop, h = 0.6, 0.01
    table = _lag_table()
    header, rows = _simulate_ok(armsim, lag_fmu, tmp_path / "out.csv", stop=stop, step=h, start=start,
                                input_csv=_write_input_csv(tmp_path / "in.csv", table),
                                sets=[("T", LAG_T)], env=lag_env)
    res = simulate_fmu(str(lag_fmu), start_time=start, stop_time=stop, output_interval=h, input=table,
                       start_values={"T": LAG_T}, output=["y"])
    assert len(res) == round((stop - start) / h) + 1
    _assert_rows_match(header, rows, res, ["y"])
    # Not a comparison of constants: y rises after the step and falls along the ramp.
    y = res["y"]
    assert y.max() > 0.5 and y[-1] < y.max() - 0.4


# --------------------------------------------------------------------------- 2. our controller FMU

GAINS = [("kp", 50.0), ("ki", 80.0), ("kd", 2.0)]  # not the defaults 34 / 97 / 1.5


def _controller_table():
    """elbow_angle: at the reference until 0.05 s, a ramp 10 deg down (extension) over
    [0.05, 0.15], held, a 4 deg step back up at 0.3 s; elbow_angle_reference: 88 deg,
    stepping 2 deg down at 0.4 s. Both inputs given in every row."""
    d = math.radians
    r0 = START["elbow_angle_reference"]
    assert abs(r0 - THETA0) < 1e-15
    pts = [(0.0, THETA0, r0), (0.05, THETA0, r0), (0.15, THETA0 - d(10), r0),
           (0.3, THETA0 - d(10), r0), (0.3, THETA0 - d(6), r0),
           (0.4, THETA0 - d(6), r0), (0.4, THETA0 - d(6), r0 - d(2)), (0.5, THETA0 - d(6), r0 - d(2))]
    return np.array(pts, dtype=[("time", np.float64), ("elbow_angle", np.float64),
                                ("elbow_angle_reference", np.float64)])


def test_controller_matches_fmpy(armsim, controller_fmu, tmp_path):
    stop, h = 0.5, 1e-3
    table = _controller_table()
    header, rows = _simulate_ok(armsim, controller_fmu, tmp_path / "out.csv", stop=stop, step=h,
                                input_csv=_write_input_csv(tmp_path / "in.csv", table), sets=GAINS)
    res = simulate_fmu(str(controller_fmu), start_time=0.0, stop_time=stop, output_interval=h,
                       input=table, start_values=dict(GAINS), output=OUTPUTS)
    assert len(res) == 501
    _assert_rows_match(header, rows, res, OUTPUTS)
    # The comparison is not one of constants: the activations leave the co-contraction
    # baseline (flexors up, extensors down after the extension), the delay shows the ramp.
    a_f, a_e = res["flexor_activation"], res["extensor_activation"]
    assert a_f[0] == pytest.approx(START["c_f"], abs=1e-12) and a_e[0] == pytest.approx(START["c_e"], abs=1e-12)
    assert a_f.max() - a_f.min() > 0.05 and a_e.max() - a_e.min() > 0.02
    assert res["delayed_elbow_angle"].min() < THETA0 - math.radians(9)
    # The gains were applied: the default gains give a different moment demand.
    res_default = simulate_fmu(str(controller_fmu), start_time=0.0, stop_time=stop, output_interval=h,
                               input=table, output=["moment_demand"])
    assert np.abs(res_default["moment_demand"] - rows[:, 1 + OUTPUTS.index("moment_demand")]).max() > 0.1


# --------------------------------------------------------------------------- 3. errors

def test_missing_fmu(armsim, tmp_path):
    missing = tmp_path / "no_such_model.fmu"
    out = tmp_path / "out.csv"
    _expect_failure(_run(armsim, missing, out, stop=0.1, step=1e-3), out, str(missing))


def test_corrupt_fmu(armsim, tmp_path):
    corrupt = tmp_path / "corrupt.fmu"
    corrupt.write_bytes(random.Random(20261213).randbytes(4096))
    out = tmp_path / "out.csv"
    _expect_failure(_run(armsim, corrupt, out, stop=0.1, step=1e-3), out, str(corrupt))


def test_guid_mismatch(armsim, controller_fmu, tmp_path):
    """modelDescription.xml with another GUID than the library's: fmi2Instantiate refuses."""
    fake = "{12345678-9abc-def0-1234-56789abcdef0}"
    assert GUID != fake

    def rewrite(xml):
        new, n = re.subn(r'guid="[^"]*"', f'guid="{fake}"', xml, count=1)
        assert n == 1
        return new

    # The repacking itself is sound: the same archive with the GUID untouched runs.
    same = _repack(controller_fmu, tmp_path / "same.fmu", lambda xml: xml)
    _simulate_ok(armsim, same, tmp_path / "same.csv", stop=0.01, step=1e-3)
    wrong = _repack(controller_fmu, tmp_path / "wrong_guid.fmu", rewrite)
    out = tmp_path / "out.csv"
    _expect_failure(_run(armsim, wrong, out, stop=0.01, step=1e-3), out, "guid", fake)


def test_set_unknown_variable(armsim, controller_fmu, tmp_path):
    out = tmp_path / "out.csv"
    proc = _run(armsim, controller_fmu, out, stop=0.01, step=1e-3, sets=[("no_such_variable", "1")])
    _expect_failure(proc, out, "no_such_variable")


def test_input_csv_with_unknown_column(armsim, controller_fmu, tmp_path):
    table = np.array([(0.0, THETA0, 0.0), (0.01, THETA0, 1.0)],
                     dtype=[("time", np.float64), ("elbow_angle", np.float64), ("no_such_input", np.float64)])
    out = tmp_path / "out.csv"
    proc = _run(armsim, controller_fmu, out, stop=0.01, step=1e-3,
                input_csv=_write_input_csv(tmp_path / "in.csv", table))
    _expect_failure(proc, out, "no_such_input")
