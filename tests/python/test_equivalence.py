"""The FMU and the controller crate, fed the same inputs, give the same outputs
(to 1e-12; in practice bit-identical): the FMI layer adds nothing to the law.
The crate is driven by fmu/examples/reference_run.rs, with variable step sizes."""
import csv
import math
import subprocess

import numpy as np

from helpers import Instance, OUTPUTS, THETA0


def input_table():
    # Irregular communication steps (0.3 ms to 2.7 ms), a moving angle and a reference
    # change: exercises the delay interpolation and variable step sizes.
    rng = np.random.default_rng(7)
    h = rng.uniform(0.3e-3, 2.7e-3, size=700)
    t = np.concatenate([[0.0], np.cumsum(h)])
    y = THETA0 + 0.15 * np.sin(2 * math.pi * 1.3 * t) * (t > 0.1)
    r = np.where(t > 0.8, THETA0 - 0.1, THETA0)
    return t, y, r


def test_fmu_equals_crate(unzipdir, reference_run, tmp_path):
    t, y, r = input_table()
    gains = (23.7, 5.0, 5.3)
    src = tmp_path / "inputs.csv"
    with open(src, "w") as f:
        f.write("time,elbow_angle,elbow_angle_reference\n")
        for row in zip(t, y, r):
            f.write(",".join(repr(float(x)) for x in row) + "\n")
    out = tmp_path / "outputs.csv"
    subprocess.run([str(reference_run), str(src), str(out), *map(str, gains)], check=True)
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(t)

    inst = Instance(unzipdir)
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.set(kp=gains[0], ki=gains[1], kd=gains[2], elbow_angle=y[0], elbow_angle_reference=r[0])
    inst.fmu.exitInitializationMode()
    worst = 0.0
    for k in range(len(t)):
        if k > 0:
            inst.set(elbow_angle=y[k - 1], elbow_angle_reference=r[k - 1])
            inst.fmu.doStep(t[k - 1], t[k] - t[k - 1])
        got = inst.outputs()
        for name in OUTPUTS:
            worst = max(worst, abs(got[name] - float(rows[k][name])))
    inst.free()
    assert worst <= 1e-12, worst
