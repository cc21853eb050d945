"""The FMI 2.0 / 3.0 C functions the runtime calls, bound with ctypes from an FMU's binary.

A small binding of our own, so that every call returns the FMU's status as it is (warning,
discard, error, fatal: the runtime acts on each as the standard says) and the library is loaded
and unloaded exactly once per instance. fmpy supplies what is not the runtime's business: the
archive's extraction, the model description, the platform names and ``freeLibrary``.

``Library(unzip_dir, model_identifier, major, generation_tool)`` loads
``binaries/<platform>/<id>.<ext>``;
``lib.fn(name)`` is the function with its prototype declared here (None when the binary does not
export it), ``lib.unload()`` unloads it (once).
"""

from __future__ import annotations

import ctypes
import os
import sys
from ctypes import POINTER, c_bool, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path
from typing import Any

from zerog_fmu.runtime.fmitypes import FMI2_TYPES, FMI3_TYPES

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
TERMINATE = 6  # not an FMI status: the FMU asked to end the simulation (fmi2Terminated, terminateSimulation)
STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending", "terminate request")

# fmi2StatusKind / fmi2Type
FMI2_DO_STEP_STATUS, FMI2_PENDING_STATUS, FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = range(4)
FMI2_MODEL_EXCHANGE, FMI2_CO_SIMULATION = 0, 1

VR = POINTER(c_uint)
DP = POINTER(c_double)


class Fmi2EventInfo(ctypes.Structure):
    _fields_ = [
        ("newDiscreteStatesNeeded", c_int),
        ("terminateSimulation", c_int),
        ("nominalsOfContinuousStatesChanged", c_int),
        ("valuesOfContinuousStatesChanged", c_int),
        ("nextEventTimeDefined", c_int),
        ("nextEventTime", c_double),
    ]


def _fmi2_prototypes() -> dict[str, tuple]:
    c = c_void_p
    p: dict[str, tuple] = {
        "fmi2Instantiate": (c_void_p, c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int, c_int),
        "fmi2FreeInstance": (None, c),
        "fmi2SetupExperiment": (c_int, c, c_int, c_double, c_double, c_int, c_double),
        "fmi2EnterInitializationMode": (c_int, c),
        "fmi2ExitInitializationMode": (c_int, c),
        "fmi2Terminate": (c_int, c),
        "fmi2Reset": (c_int, c),
        "fmi2DoStep": (c_int, c, c_double, c_double, c_int),
        "fmi2GetBooleanStatus": (c_int, c, c_int, POINTER(c_int)),
        "fmi2GetRealStatus": (c_int, c, c_int, DP),
        "fmi2GetFMUstate": (c_int, c, POINTER(c_void_p)),
        "fmi2SetFMUstate": (c_int, c, c_void_p),
        "fmi2FreeFMUstate": (c_int, c, POINTER(c_void_p)),
        "fmi2EnterEventMode": (c_int, c),
        "fmi2NewDiscreteStates": (c_int, c, POINTER(Fmi2EventInfo)),
        "fmi2EnterContinuousTimeMode": (c_int, c),
        "fmi2CompletedIntegratorStep": (c_int, c, c_int, POINTER(c_int), POINTER(c_int)),
        "fmi2SetTime": (c_int, c, c_double),
        "fmi2SetContinuousStates": (c_int, c, DP, c_size_t),
        "fmi2GetDerivatives": (c_int, c, DP, c_size_t),
        "fmi2GetEventIndicators": (c_int, c, DP, c_size_t),
        "fmi2GetContinuousStates": (c_int, c, DP, c_size_t),
        "fmi2GetDirectionalDerivative": (c_int, c, VR, c_size_t, VR, c_size_t, DP, DP),
    }
    for api in ("Real", "Integer", "Boolean", "String"):
        t = FMI2_TYPES[api].ctype
        p[f"fmi2Get{api}"] = (c_int, c, VR, c_size_t, POINTER(t))
        p[f"fmi2Set{api}"] = (c_int, c, VR, c_size_t, POINTER(t))
    return p


def _fmi3_prototypes() -> dict[str, tuple]:
    c = c_void_p
    bp = POINTER(c_bool)
    p: dict[str, tuple] = {
        "fmi3InstantiateCoSimulation": (
            c_void_p,
            c_char_p,
            c_char_p,
            c_char_p,
            c_bool,
            c_bool,
            c_bool,
            c_bool,
            VR,
            c_size_t,
            c_void_p,
            c_void_p,
            c_void_p,
        ),  # fmt: skip
        "fmi3InstantiateModelExchange": (
            c_void_p,
            c_char_p,
            c_char_p,
            c_char_p,
            c_bool,
            c_bool,
            c_void_p,
            c_void_p,
        ),
        "fmi3FreeInstance": (None, c),
        "fmi3EnterInitializationMode": (c_int, c, c_bool, c_double, c_double, c_bool, c_double),
        "fmi3ExitInitializationMode": (c_int, c),
        "fmi3Terminate": (c_int, c),
        "fmi3Reset": (c_int, c),
        "fmi3DoStep": (c_int, c, c_double, c_double, c_bool, bp, bp, bp, DP),
        "fmi3GetFMUState": (c_int, c, POINTER(c_void_p)),
        "fmi3SetFMUState": (c_int, c, c_void_p),
        "fmi3FreeFMUState": (c_int, c, POINTER(c_void_p)),
        "fmi3EnterEventMode": (c_int, c),
        "fmi3UpdateDiscreteStates": (c_int, c, bp, bp, bp, bp, bp, DP),
        "fmi3EnterContinuousTimeMode": (c_int, c),
        "fmi3CompletedIntegratorStep": (c_int, c, c_bool, bp, bp),
        "fmi3SetTime": (c_int, c, c_double),
        "fmi3SetContinuousStates": (c_int, c, DP, c_size_t),
        "fmi3GetContinuousStateDerivatives": (c_int, c, DP, c_size_t),
        "fmi3GetEventIndicators": (c_int, c, DP, c_size_t),
        "fmi3GetContinuousStates": (c_int, c, DP, c_size_t),
        "fmi3GetNumberOfEventIndicators": (c_int, c, POINTER(c_size_t)),
        "fmi3GetNumberOfContinuousStates": (c_int, c, POINTER(c_size_t)),
        "fmi3GetDirectionalDerivative": (c_int, c, VR, c_size_t, VR, c_size_t, DP, c_size_t, DP, c_size_t),
        "fmi3GetBinary": (c_int, c, VR, c_size_t, POINTER(c_size_t), POINTER(c_void_p), c_size_t),
        "fmi3SetBinary": (c_int, c, VR, c_size_t, POINTER(c_size_t), POINTER(c_void_p), c_size_t),
    }
    for api, t in FMI3_TYPES.items():
        if api in ("Binary", "Enumeration", "Clock"):
            continue
        p[f"fmi3Get{api}"] = (c_int, c, VR, c_size_t, POINTER(t.ctype), c_size_t)
        p[f"fmi3Set{api}"] = (c_int, c, VR, c_size_t, POINTER(t.ctype), c_size_t)
    return p


PROTOTYPES = {2: _fmi2_prototypes(), 3: _fmi3_prototypes()}

FMI2_LOGGER = ctypes.CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
FMI2_ALLOCATE = ctypes.CFUNCTYPE(c_void_p, c_size_t, c_size_t)
FMI2_FREE = ctypes.CFUNCTYPE(None, c_void_p)
FMI2_STEP_FINISHED = ctypes.CFUNCTYPE(None, c_void_p, c_int)
FMI3_LOG_MESSAGE = ctypes.CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)


class Fmi2Callbacks(ctypes.Structure):
    _fields_ = [
        ("logger", FMI2_LOGGER),
        ("allocateMemory", FMI2_ALLOCATE),
        ("freeMemory", FMI2_FREE),
        ("stepFinished", c_void_p),
        ("componentEnvironment", c_void_p),
    ]


def _libc():
    if sys.platform == "win32":
        return ctypes.cdll.msvcrt
    return ctypes.CDLL(None)


_LIBC = _libc()
_calloc = _LIBC.calloc
_calloc.restype, _calloc.argtypes = c_void_p, [c_size_t, c_size_t]
_free = _LIBC.free
_free.restype, _free.argtypes = None, [c_void_p]
ALLOCATE = FMI2_ALLOCATE(lambda n, size: _calloc(n, size))
FREE = FMI2_FREE(lambda p: _free(p))


PYTHONFMU_RELEASE = "finalizePythonInterpreter"


class Library:
    """An FMU's shared library for one instance: loaded once, unloaded once."""

    def __init__(self, unzip_dir: str | Path, model_identifier: str, major: int, generation_tool: str = ""):
        import fmpy

        folder = fmpy.platform if major == 2 else fmpy.platform_tuple
        binaries = Path(unzip_dir) / "binaries" / folder
        path = binaries / f"{model_identifier}{fmpy.sharedLibraryExtension}"
        if not path.is_file():
            raise OSError(f"the FMU has no binary {path.relative_to(unzip_dir)} for this platform")
        self._dll_dir = os.add_dll_directory(str(binaries)) if sys.platform == "win32" else None  # type: ignore[attr-defined]
        self.major = major
        self.generation_tool = generation_tool or ""
        self.dll: Any = ctypes.CDLL(str(path))
        self.handle = self.dll._handle
        self._bound: dict[str, Any] = {}

    def fn(self, name: str):
        """The FMI function ``name`` with its prototype, or None when the binary lacks it."""
        if name in self._bound:
            return self._bound[name]
        try:
            f = getattr(self.dll, name)
        except AttributeError:
            f = None
        if f is not None:
            restype, *argtypes = PROTOTYPES[self.major][name]
            f.restype, f.argtypes = restype, argtypes
        self._bound[name] = f
        return f

    def unchecked(self, name: str):
        """The FMI function ``name`` without ctypes' conversion of its arguments (about half the cost
        of a call), for the loop's bound calls (``fmuslave.FmuSlave.bind_typed``): the caller passes
        every argument as the ctypes type of its prototype. None when the binary lacks it."""
        if self.fn(name) is None:
            return None
        f = self.dll._FuncPtr((name, self.dll))
        f.restype = PROTOTYPES[self.major][name][0]
        return f

    def _release_exporter_state(self) -> None:
        """Release what an exporter's binary keeps for the process while the process is still
        whole. PythonFMU (0.7, FMI 2.0) keeps its interpreter state in a static shared_ptr and
        resets it again in a library destructor (``finalizePythonInterpreter``); its binary can
        never be unloaded (C++ unique symbols), so that destructor runs at process exit after the
        static was already destroyed: a write into the freed control block, which glibc reports now
        and then as ``free(): corrupted unsorted chunks``, killing the process after a complete
        run. Calling it here, after the instance was freed, leaves it nothing to do at exit (an
        instance left FATAL is never freed, so its library keeps the defect). Only for binaries
        whose model description names PythonFMU as its generation tool."""
        if not self.generation_tool.startswith("PythonFMU"):
            return
        release = getattr(self.dll, PYTHONFMU_RELEASE, None)
        if release is not None:
            release.restype, release.argtypes = None, []
            release()

    def unload(self) -> None:
        if self.dll is None:
            return
        from fmpy import freeLibrary

        self._release_exporter_state()
        self._bound.clear()
        handle, self.dll = self.handle, None
        try:
            freeLibrary(handle)
        except OSError:
            pass
        if self._dll_dir is not None:
            self._dll_dir.close()


def status_text(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"
