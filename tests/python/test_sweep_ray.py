"""scripts/sweep_ray.py against `armsim sweep`: the Ray run of a study (one task per
point on a local Ray cluster, the binary and the study shipped as the runtime_env
working_dir) writes the same sweep.csv, byte for byte, as the local sweep.

The expectation is independent of the Ray path: the local file comes from one
`armsim sweep` process that runs all points itself; the Ray one is put together in
Python from 1-point runs in other processes, in another folder (the unpacked
working_dir), so a row that depended on the points run beside it, on the order they
finished, or on where the study and its files were would differ."""
import json
import subprocess
import sys

from helpers import ROOT

SCRIPT = ROOT / "scripts" / "sweep_ray.py"


def sweep_local(armsim, study, out):
    subprocess.run([str(armsim), "sweep", str(study), "--out", str(out), "--quiet"],
                   check=True, cwd=ROOT)
    return (out / "sweep.csv").read_bytes()


def sweep_ray(armsim, study, out):
    subprocess.run([sys.executable, str(SCRIPT), str(study), "--out", str(out),
                    "--armsim", str(armsim)], check=True, cwd=ROOT)
    return (out / "sweep.csv").read_bytes()


def test_example_study_on_ray_writes_the_local_sweep_csv(armsim, tmp_path):
    study = ROOT / "examples" / "sweep_gains.json"
    local = sweep_local(armsim, study, tmp_path / "local")
    ray = sweep_ray(armsim, study, tmp_path / "ray")
    assert ray == local
    # 16 points (4 kp x 4 kd), all complete: the file is the study's, not an empty one.
    lines = local.decode().splitlines()
    assert len(lines) == 17 and all(",true," in line for line in lines[1:])


def test_a_scenario_file_and_a_failing_point_on_ray(armsim, tmp_path):
    # The study names its scenario by a relative path, which the script must ship
    # beside it; kp 1000 without kd diverges (tests/sweep.rs), so one row carries an
    # error message with commas in it (a quoted CSV field).
    folder = tmp_path / "study"
    (folder / "scenarios").mkdir(parents=True)
    base = {"load_case": "32 without kd", "duration_s": 0.6, "load": "pulse",
            "gains": {"kp": 20, "ki": 0, "kd": 0}, "hand_mass": True}
    (folder / "scenarios" / "base.json").write_text(json.dumps(base))
    study = folder / "study.json"
    study.write_text(json.dumps({"scenario": "scenarios/base.json",
                                 "grid": [{"name": "kp", "values": [20, 1000]},
                                          {"name": "t_de", "values": [0.034]}]}))
    local = sweep_local(armsim, study, tmp_path / "local")
    ray = sweep_ray(armsim, study, tmp_path / "ray")
    assert ray == local
    rows = local.decode().splitlines()[1:]
    assert rows[0].endswith(",true,")
    assert ",false,\"stopped early" in rows[1] and "diverged" in rows[1], rows[1]
