"""A controller FMU that misbehaves on request, as a pythonfmu co-simulation slave.

For the tests of what armsim does when an FMU fails (tests/python/test_misbehaving_fmu.py,
docs/reliability.md "A misbehaving FMU"). It has the controller's interface
(modelDescription/modelDescription.xml: the two inputs, the five outputs the master
reads, the 14 parameters), so `armsim run --fmu` can couple it to the FE arm as well
as `armsim simulate` can run it alone. It does not control anything: its outputs are
constant co-contraction activations, so a run's history up to the fault is known.

The fault is chosen by two parameters, whose start values come from the environment
variable ARMSIM_TEST_FAULT="<kind>@<time>" (read when the slave is instantiated, so a
command without `--set`, like `armsim run`, can choose it too):

* fault: 0 none, 1 "discard" (do_step returns False, which pythonfmu 0.7.0's
  fmi2DoStep reports as fmi2Discard), 2 "hang" (do_step sleeps for an hour), 3 "nan"
  (the outputs become NaN), 4 "raise" (do_step raises a Python exception, which
  pythonfmu reports as fmi2Fatal);
* fault_time: the first step starting at or after this time misbehaves [s].

pythonfmu's fmi2DoStep returns only fmi2OK, fmi2Discard or fmi2Fatal (and has no
asynchronous steps), so fmi2Error and fmi2Pending are tested in Rust with a fake FMU
(solver/src/cosim/fmi/fake.rs).

Only the standard library and pythonfmu are imported (see first_order_lag.py).
"""
import math
import os
import time

from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Variability
from pythonfmu.fmi2slave import Fmi2Slave, Integer, Real

KINDS = {"none": 0, "discard": 1, "hang": 2, "nan": 3, "raise": 4}

# The controller's parameters (controller/src/params.rs PARAMETERS), accepted and unused.
PARAMETERS = ["kp", "ki", "kd", "t_f", "t_de", "t_ne", "t_naa", "t_nad", "M_f", "M_e",
              "c_f", "c_e", "a_min", "max_internal_step"]

# The outputs before the fault: the activations of the controller's co-contraction at
# rest (modelDescription.xml's start values of c_f and c_e are of this size).
FLEXOR = 0.03
EXTENSOR = 0.05


def _fault_from_environment():
    spec = os.environ.get("ARMSIM_TEST_FAULT", "none@0")
    kind, _, at = spec.partition("@")
    return KINDS[kind], float(at or 0.0)


class Misbehaving(Fmi2Slave):
    author = "armsim tests"
    description = "Constant co-contraction outputs, then the fault chosen by `fault` at `fault_time`"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fault, self.fault_time = _fault_from_environment()
        self.elbow_angle = 0.0
        self.elbow_angle_reference = 0.0
        self.flexor_activation = FLEXOR
        self.extensor_activation = EXTENSOR
        self.moment_demand = 0.0
        self.flexor_excitation = FLEXOR
        self.extensor_excitation = EXTENSOR
        for name in ("elbow_angle", "elbow_angle_reference"):
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous))
        for name in ("flexor_activation", "extensor_activation", "moment_demand",
                     "flexor_excitation", "extensor_excitation"):
            # initial="exact": the start value is the value at t0 (no InitialUnknowns).
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact, start=getattr(self, name)))
        for name in PARAMETERS:
            setattr(self, name, 1.0)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Integer("fault", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable,
                                       description="0 none, 1 discard, 2 hang, 3 nan, 4 raise"))
        self.register_variable(Real("fault_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable,
                                    description="the first step starting at or after it misbehaves [s]"))

    def do_step(self, current_time, step_size):
        # Half a step of slack: the master's communication points carry round-off.
        if self.fault == 0 or current_time < self.fault_time - 0.5 * step_size:
            return True
        if self.fault == 1:
            return False
        if self.fault == 2:
            time.sleep(3600.0)
            return True
        if self.fault == 3:
            for name in ("flexor_activation", "extensor_activation", "moment_demand",
                         "flexor_excitation", "extensor_excitation"):
                setattr(self, name, math.nan)
            return True
        raise RuntimeError(f"misbehaving on purpose at t = {current_time}")
