"""Helpers shared by the FMU tests: paths, the variable table read from the XML, and
an instance wrapper that records the FMU's log messages."""
import ctypes
import math
import pathlib
import xml.etree.ElementTree as ET

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE)
from fmpy.logging import addLoggerProxy

ROOT = pathlib.Path(__file__).resolve().parents[2]
XML_PATH = ROOT / "modelDescription" / "modelDescription.xml"
FMU_PATH = ROOT / "dist" / "NeuromuscularController.fmu"
MODEL_IDENTIFIER = "NeuromuscularController"

_root = ET.parse(XML_PATH).getroot()
GUID = _root.get("guid")
VARIABLES = {sv.get("name"): sv for sv in _root.iter("ScalarVariable")}
VR = {name: int(sv.get("valueReference")) for name, sv in VARIABLES.items()}
START = {name: float(sv.find("Real").get("start")) for name, sv in VARIABLES.items()
         if sv.find("Real").get("start") is not None}
OUTPUTS = [n for n, sv in VARIABLES.items() if sv.get("causality") == "output"]
THETA0 = math.radians(88.0)
ERROR = 3
FATAL = 4


class Instance:
    """One FMU instance with its own logger that records (status, category, message)."""

    def __init__(self, unzipdir, name="instance", logging_on=False):
        self.messages = []
        self.fmu = FMU2Slave(guid=GUID, unzipDirectory=unzipdir,
                             modelIdentifier=MODEL_IDENTIFIER, instanceName=name)

        def log(env, instance_name, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        # Keep every ctypes object alive as long as the instance.
        self._log = fmi2CallbackLoggerTYPE(log)
        self._alloc = fmi2CallbackAllocateMemoryTYPE(ctypes.cdll.LoadLibrary(None).calloc)
        self._free = fmi2CallbackFreeMemoryTYPE(ctypes.cdll.LoadLibrary(None).free)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._log
        self.callbacks.allocateMemory = self._alloc
        self.callbacks.freeMemory = self._free
        # FMPy's native proxy formats the variadic message ("%s" + argument) for Python.
        addLoggerProxy(ctypes.byref(self.callbacks))
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def initialize(self, start_time=0.0, stop_time=None, **values):
        self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        if values:
            self.set(**values)
        self.fmu.exitInitializationMode()
        return self

    def set(self, **values):
        self.fmu.setReal([VR[k] for k in values], list(values.values()))

    def get(self, *names):
        return self.fmu.getReal([VR[n] for n in names])

    def outputs(self):
        return dict(zip(OUTPUTS, self.get(*OUTPUTS)))

    def errors(self):
        return [m for s, _, m in self.messages if s >= ERROR]

    def expect_error(self, call, *args, contains):
        """`call(*args)` must fail with fmi2Error and log one message containing `contains`."""
        before = len(self.errors())
        try:
            call(*args)
        except FMICallException as e:
            assert e.status == ERROR, e
        else:
            raise AssertionError(f"{call} succeeded")
        new = self.errors()[before:]
        assert len(new) == 1, new
        assert contains in new[0], new[0]
        return new[0]

    def free(self):
        self.fmu.freeInstance()
