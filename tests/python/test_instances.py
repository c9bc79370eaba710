"""Several independent instances in one process (canBeInstantiatedOnlyOncePerProcess
is false): interleaved instances with different gains give exactly what each gives alone."""
import math

from helpers import Instance, OUTPUTS, THETA0

H = 1e-3
STEPS = 400


def angle(k):
    return THETA0 - 0.1 * math.sin(0.02 * k)


def run_alone(unzipdir, name, gains):
    inst = Instance(unzipdir, name).initialize(**gains)
    rows = []
    for k in range(STEPS):
        inst.set(elbow_angle=angle(k))
        inst.fmu.doStep(k * H, H)
        rows.append(inst.get(*OUTPUTS))
    inst.free()
    return rows


def test_two_instances_do_not_interfere(unzipdir):
    gains_a, gains_b = {}, {"kp": 15.0, "ki": 0.0, "kd": 1.5}
    alone_a = run_alone(unzipdir, "a", gains_a)
    alone_b = run_alone(unzipdir, "b", gains_b)
    a = Instance(unzipdir, "a").initialize(**gains_a)
    b = Instance(unzipdir, "b", logging_on=True).initialize(**gains_b)
    rows_a, rows_b = [], []
    for k in range(STEPS):
        a.set(elbow_angle=angle(k))
        b.set(elbow_angle=angle(k))
        a.fmu.doStep(k * H, H)
        b.fmu.doStep(k * H, H)
        rows_a.append(a.get(*OUTPUTS))
        rows_b.append(b.get(*OUTPUTS))
    assert rows_a == alone_a and rows_b == alone_b
    assert rows_a[-1] != rows_b[-1]  # different gains do make a difference
    # An error in one instance leaves the other running.
    b.expect_error(lambda: b.fmu.doStep(0.0, H), contains="does not match")
    a.fmu.doStep(STEPS * H, H)
    # Logging is per instance: b was instantiated with logging on, a was not.
    assert any(cat == "logCalls" for _, cat, _ in b.messages)
    assert a.messages == []
    b.free()
    a.fmu.doStep((STEPS + 1) * H, H)
    a.free()
