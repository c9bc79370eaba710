"""fmpy.simulate_fmu with an input table: an 8 deg extension of the elbow at t = 0.5 s."""
import math

import numpy as np
from fmpy import simulate_fmu

from helpers import START, THETA0


def test_simulate_with_input_table(fmu_path):
    t_step = 0.5
    inputs = np.array(
        [(0.0, THETA0), (t_step, THETA0), (t_step, THETA0 - math.radians(8.0)), (2.0, THETA0 - math.radians(8.0))],
        dtype=[("time", np.float64), ("elbow_angle", np.float64)],
    )
    res = simulate_fmu(str(fmu_path), stop_time=2.0, output_interval=1e-3, input=inputs,
                       output=["flexor_activation", "extensor_activation", "moment_demand",
                               "delayed_elbow_angle"])
    t = res["time"]
    a_f, a_e, u = res["flexor_activation"], res["extensor_activation"], res["moment_demand"]
    c_f, c_e, a_min = START["c_f"], START["c_e"], START["a_min"]
    # At rest before the step (and for the 34 ms neural delay after it): the
    # co-contraction steady state, no moment demand.
    quiet = t < t_step + START["t_de"] - 2e-3
    assert np.allclose(a_f[quiet], c_f, rtol=0, atol=1e-12)
    assert np.allclose(a_e[quiet], c_e, rtol=0, atol=1e-12)
    assert np.allclose(u[quiet], 0.0, atol=1e-12)
    # The arm extended below the reference: the controller flexes (u > 0), flexors up,
    # extensors down, the integral keeps u growing; all activations within bounds.
    late = t > 1.0
    assert (u[late] > 34 * math.radians(8.0)).all()
    assert (a_f[late] > c_f).all() and (a_e[late] < c_e).all()
    assert ((a_f >= a_min) & (a_f <= 1) & (a_e >= a_min) & (a_e <= 1)).all()
    # The delayed angle is the input 34 ms earlier.
    k = np.searchsorted(t, 1.0)
    assert abs(res["delayed_elbow_angle"][k] - (THETA0 - math.radians(8.0))) < 1e-12
