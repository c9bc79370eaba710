"""The packaged FMU against FMPy's validator and against its own model description."""
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from helpers import (GUID, Instance, MODEL_IDENTIFIER, OUTPUTS, START, VARIABLES, VR, XML_PATH)


def test_fmpy_validation_finds_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_archive_layout_and_packed_xml_is_the_source(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        names = set(z.namelist())
        assert {"modelDescription.xml", f"binaries/linux64/{MODEL_IDENTIFIER}.so",
                "documentation/index.html"} <= names
        assert z.read("modelDescription.xml") == XML_PATH.read_bytes()
        doc = z.read("documentation/index.html").decode()
    for name in VARIABLES:
        assert f"<td>{name}</td>" in doc, name
    assert "Table 2" in doc and "simulation 27" in doc


def test_declared_capabilities(fmu_path):
    md = read_model_description(str(fmu_path))
    cs = md.coSimulation
    assert md.fmiVersion == "2.0" and cs.modelIdentifier == MODEL_IDENTIFIER
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.canBeInstantiatedOnlyOncePerProcess
    # No direct feedthrough: every output is listed with no dependency.
    assert [u.variable.name for u in md.outputs] == OUTPUTS
    assert all(u.dependencies == [] for u in md.outputs)


def test_library_agrees_with_the_xml(unzipdir):
    """What the library does equals what the XML says: start values (read back from the
    FMU), causality (outputs cannot be set), variability (fixed parameters cannot be set
    after initialization, tunable ones can)."""
    inst = Instance(unzipdir)
    inst.initialize()
    for name, sv in VARIABLES.items():
        value = inst.get(name)[0]
        if name in START:
            assert value == START[name], name
        causality, variability = sv.get("causality"), sv.get("variability")
        if causality == "output":
            inst.expect_error(lambda: inst.set(**{name: 0.5}), contains="output")
            inst.fmu.reset()
            inst.initialize()
        elif causality == "parameter" and variability == "fixed":
            inst.expect_error(lambda: inst.set(**{name: value}), contains="fixed")
            inst.fmu.reset()
            inst.initialize()
        else:
            inst.set(**{name: value})  # inputs and tunable parameters: accepted
    inst.free()


def test_guid_of_the_library_is_the_xml_guid(unzipdir):
    inst = Instance(unzipdir)  # instantiated with the XML's GUID: accepted
    inst.free()
    from fmpy.fmi2 import FMU2Slave
    wrong = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipdir,
                      modelIdentifier=MODEL_IDENTIFIER, instanceName="wrong")
    with pytest.raises(Exception, match="Failed to instantiate"):
        wrong.instantiate()
    wrong.freeLibrary()


def test_outputs_do_not_change_when_inputs_are_set(unzipdir):
    """What `dependencies=""` promises: no direct feedthrough. Setting the inputs between
    steps leaves the outputs as the last fmi2DoStep computed them; the next step uses them."""
    inst = Instance(unzipdir).initialize()
    for k in range(50):
        inst.fmu.doStep(k * 1e-3, 1e-3)
    before = inst.outputs()
    inst.set(elbow_angle=0.5, elbow_angle_reference=2.0)
    assert inst.outputs() == before
    inst.fmu.doStep(0.05, 1e-3)
    after = inst.outputs()
    assert after != before  # the reference jump reaches u at once (e = r - y_d)
    inst.free()
