"""Session fixtures: the packaged FMU (built by scripts/build_fmu.sh when missing or
older than its sources), its unzipped directory, and the reference_run example binary
that drives the controller crate directly."""
import os
import pathlib
import subprocess
import sys

import fmpy
import pytest

from helpers import FMU_PATH, ROOT

# scripts/forearm_1dof.py, the 1-DOF plant shared with the main job.
sys.path.insert(0, str(ROOT / "scripts"))


def _newest_source_mtime():
    paths = [ROOT / "Cargo.lock", ROOT / "modelDescription" / "modelDescription.xml",
             ROOT / "scripts" / "build_fmu.sh"]
    for folder in ("fmu", "controller/src"):
        paths += [p for p in (ROOT / folder).rglob("*") if p.is_file() and "target" not in p.parts]
    return max(p.stat().st_mtime for p in paths if p.exists())


@pytest.fixture(scope="session")
def fmu_path():
    if not FMU_PATH.exists() or FMU_PATH.stat().st_mtime < _newest_source_mtime():
        subprocess.run(["bash", str(ROOT / "scripts" / "build_fmu.sh")], check=True, cwd=ROOT)
    return FMU_PATH


@pytest.fixture(scope="session")
def unzipdir(fmu_path, tmp_path_factory):
    return fmpy.extract(str(fmu_path), unzipdir=str(tmp_path_factory.mktemp("fmu")))


@pytest.fixture(scope="session")
def reference_run():
    """Path of the release build of fmu/examples/reference_run.rs."""
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    subprocess.run(["cargo", "build", "--release", "--example", "reference_run",
                    "-p", "neuromuscular-controller-fmu"], check=True, cwd=ROOT)
    exe = target / "release" / "examples" / "reference_run"
    assert exe.exists(), exe
    return exe


@pytest.fixture(scope="session")
def armsim():
    """The armsim binary: $ARMSIM, else the release build of the workspace (built here:
    a no-op after scripts/test.sh's `cargo test --workspace --release`)."""
    if os.environ.get("ARMSIM"):
        exe = pathlib.Path(os.environ["ARMSIM"])
        if not exe.is_absolute():
            exe = ROOT / exe
    else:
        target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
        if not target.is_absolute():
            target = ROOT / target
        subprocess.run(["cargo", "build", "--release", "-p", "solver", "--bin", "armsim"], check=True, cwd=ROOT)
        exe = target / "release" / "armsim"
    if not exe.is_file():
        pytest.fail(f"armsim not found at {exe}: build it with `cargo build --release -p solver --bin armsim` "
                    "(scripts/test.sh does) or point $ARMSIM at it")
    return exe
