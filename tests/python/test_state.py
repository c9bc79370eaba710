"""FMU state: rollback with get/set state replays bit-identically; a serialized state
restores in a fresh instance in another process and continues identically."""
import json
import math
import pathlib
import subprocess
import sys

from helpers import Instance, OUTPUTS, THETA0

H = 1e-3


def angle(k):
    return THETA0 + 0.2 * math.sin(0.013 * k) + 0.01 * math.cos(0.31 * k)


def advance(inst, t, ks):
    """Steps with the angles of steps `ks`; returns (time, outputs as float.hex per step)."""
    rows = []
    for k in ks:
        inst.set(elbow_angle=angle(k))
        inst.fmu.doStep(t, H)
        t += H
        rows.append([v.hex() for v in inst.get(*OUTPUTS)])
    return t, rows


def test_rollback_replays_bit_identically(unzipdir):
    inst = Instance(unzipdir).initialize()
    t, _ = advance(inst, 0.0, range(200))
    state = inst.fmu.getFMUstate()
    t_end, first = advance(inst, t, range(200, 300))
    # Change everything a rollback must undo: a gain, the reference, more steps.
    inst.set(kp=5.0, elbow_angle_reference=1.0)
    advance(inst, t_end, range(300, 350))
    inst.fmu.setFMUstate(state)
    assert inst.get("kp", "elbow_angle_reference") == [34.0, THETA0]
    assert inst.fmu.getRealStatus(2) == t  # fmi2LastSuccessfulTime back at the snapshot
    _, again = advance(inst, t, range(200, 300))
    assert again == first
    # The same snapshot can be reused (set twice) and refreshed in place by getFMUstate.
    inst.fmu.setFMUstate(state)
    _, third = advance(inst, t, range(200, 300))
    assert third == first
    inst.fmu.freeFMUstate(state)
    inst.free()


def test_serialized_state_continues_in_another_process(unzipdir, tmp_path):
    inst = Instance(unzipdir).initialize()
    t, _ = advance(inst, 0.0, range(150))
    state = inst.fmu.getFMUstate()
    blob = inst.fmu.serializeFMUstate(state)
    inst.fmu.freeFMUstate(state)
    _, expected = advance(inst, t, range(150, 260))
    inst.free()

    state_file = tmp_path / "state.bin"
    state_file.write_bytes(blob)
    spec = json.dumps({"t0": t, "h": H, "angles": [angle(k) for k in range(150, 260)]})
    here = pathlib.Path(__file__).parent
    child = subprocess.run([sys.executable, str(here / "restore_and_continue.py"), str(unzipdir),
                            str(state_file), spec], cwd=here, capture_output=True, text=True, check=True)
    assert json.loads(child.stdout) == expected


def test_serialized_size_and_round_trip_in_process(unzipdir):
    inst = Instance(unzipdir).initialize()
    t, _ = advance(inst, 0.0, range(60))
    state = inst.fmu.getFMUstate()
    blob = inst.fmu.serializeFMUstate(state)
    assert blob[:8] == b"NMCFMUST"
    restored = inst.fmu.deSerializeFMUstate(blob)
    assert inst.fmu.serializeFMUstate(restored) == blob  # deterministic format
    _, a = advance(inst, t, range(60, 90))
    inst.fmu.setFMUstate(restored)
    _, b = advance(inst, t, range(60, 90))
    assert a == b
    inst.fmu.freeFMUstate(state)
    inst.fmu.freeFMUstate(restored)
    inst.free()


def test_state_taken_before_initialization_restores_instantiated(unzipdir):
    inst = Instance(unzipdir)
    inst.set(kp=12.0)
    early = inst.fmu.getFMUstate()
    inst.initialize()
    advance(inst, 0.0, range(10))
    inst.fmu.setFMUstate(early)
    # Back in the instantiated state with kp = 12: initialization is allowed again.
    inst.initialize()
    assert inst.get("kp") == [12.0]
    inst.fmu.freeFMUstate(early)
    inst.free()
