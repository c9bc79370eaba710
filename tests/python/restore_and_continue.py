"""Child process of test_state.py: restores a serialized FMU state in a fresh instance
of a fresh process and continues the run.

Usage: restore_and_continue.py UNZIPDIR STATE_FILE INPUTS_JSON -> JSON outputs on stdout
INPUTS_JSON: {"t0": ..., "h": ..., "angles": [...]}; output: one list of output values
(as float.hex strings, so the comparison is bit-exact) per step.
"""
import json
import sys

from helpers import Instance, OUTPUTS


def main(unzipdir, state_file, inputs_json):
    spec = json.loads(inputs_json)
    with open(state_file, "rb") as f:
        blob = f.read()
    inst = Instance(unzipdir, "restored")
    state = inst.fmu.deSerializeFMUstate(blob)
    inst.fmu.setFMUstate(state)
    inst.fmu.freeFMUstate(state)
    t, h, rows = spec["t0"], spec["h"], []
    for y in spec["angles"]:
        inst.set(elbow_angle=y)
        inst.fmu.doStep(t, h)
        t += h
        rows.append([v.hex() for v in inst.get(*OUTPUTS)])
    inst.free()
    json.dump(rows, sys.stdout)


if __name__ == "__main__":
    main(*sys.argv[1:4])
