"""One FMU instance: instantiated through our own ctypes binding (``fmiapi.py``), its calls
bound to preallocated buffers for the loop, and its life kept to the standard's state machine.

* The loop's calls (``bind_get``, ``bind_set``, ``bind_typed``, ``bind_step``) are partials of the
  raw FMI functions on value-reference and value arrays allocated once, each argument already of
  its C type so that ctypes converts nothing (``fmiapi.Library.unchecked``): a step makes no name
  lookups and no allocations. The slow path (start values, parameter changes, the console's
  ``get``) is ``get_value`` / ``set_value`` for every type.
* Every call returns the FMU's status. ``mark(status)`` records what it means for the instance:
  after **error** (FMI 2.0.4 section 2.1.3, FMI 3.0 section 2.2.3) the only calls allowed are
  ``fmiXSetFMUState`` (to a state got before, ``restore``), ``fmiXReset`` and ``fmiXFreeInstance``;
  after **fatal** no call at all, for any instance of that FMU. ``usable`` says whether the
  instance may be called (for anything but restore and free), ``close`` makes only the calls
  allowed in its state: terminate if it is initialised and healthy, then free; after an error
  only free; after fatal nothing (the instance and its library are left alone).
* A step that the FMU ends with a terminate request (FMI 3.0 ``terminateSimulation``; FMI 2.0
  ``fmi2Discard`` with ``fmi2GetBooleanStatus(fmi2Terminated)`` true) returns ``TERMINATE``.
"""

from __future__ import annotations

import ctypes
import shutil
from collections import deque
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from zerog_fmu.runtime.fmiapi import (
    ALLOCATE,
    DISCARD,
    ERROR,
    FATAL,
    FMI2_CO_SIMULATION,
    FMI2_LAST_SUCCESSFUL_TIME,
    FMI2_LOGGER,
    FMI2_MODEL_EXCHANGE,
    FMI2_TERMINATED,
    FMI3_LOG_MESSAGE,
    FREE,
    OK,
    TERMINATE,
    WARNING,
    Fmi2Callbacks,
    Library,
    status_text,
)
from zerog_fmu.runtime.fmitypes import FmiType, as_array
from zerog_fmu.runtime.fmuinfo import CO_SIMULATION, FmuInfo, Signal

__all__ = ["FmuSlave", "FmiCallError", "status_text"]


class FmiCallError(Exception):
    """An FMI call that returned discard, error or fatal (the status is in ``status``)."""

    def __init__(self, function: str, status: int, message: str = ""):
        self.function, self.status = function, status
        super().__init__(f"{function} returned {status_text(status)}" + (f" ({message})" if message else ""))


class FmuSlave:
    """An instantiated FMU (co-simulation, or model exchange for ``modelexchange.py``)."""

    def __init__(self, info: FmuInfo, instance_name: str):
        from fmpy import extract

        self.info = info
        self.name = instance_name
        self.major = info.fmi_major
        self.messages: deque[str] = deque(maxlen=20)
        self.warnings = 0
        self.health = OK  # OK, ERROR (free only), FATAL (nothing)
        self.initialized = False
        self.terminated = False
        self._keep: list = []  # ctypes objects the bound calls point into
        self._dir = extract(str(info.path))
        try:
            tool = getattr(info.model_description, "generationTool", None) or ""
            self.lib = Library(self._dir, info.model_identifier, self.major, tool)
            self.component = self._instantiate()
        except BaseException:
            shutil.rmtree(self._dir, ignore_errors=True)
            raise
        if not self.component:
            self.lib.unload()
            shutil.rmtree(self._dir, ignore_errors=True)
            detail = self.last_message()
            raise RuntimeError(f"{info.path.name}: instantiation failed" + (f" ({detail})" if detail else ""))

    def _instantiate(self):
        info, name = self.info, self.name.encode()
        token = info.guid.encode()
        cs = info.interface == CO_SIMULATION
        if self.major == 2:
            self._logger = FMI2_LOGGER(self._log2)
            self._callbacks = Fmi2Callbacks(self._logger, ALLOCATE, FREE, None, None)
            uri = Path(self._dir, "resources").as_uri().encode()
            kind = FMI2_CO_SIMULATION if cs else FMI2_MODEL_EXCHANGE
            return self._need("fmi2Instantiate")(name, kind, token, uri, ctypes.byref(self._callbacks), 0, 0)
        self._logger = FMI3_LOG_MESSAGE(self._log3)
        resources = (str(Path(self._dir, "resources")) + "/").encode()
        if cs:
            f = self._need("fmi3InstantiateCoSimulation")
            return f(name, token, resources, False, False, False, False, None, 0, None, self._logger, None)
        return self._need("fmi3InstantiateModelExchange")(
            name, token, resources, False, False, None, self._logger
        )

    def _need(self, function: str):
        f = self.lib.fn(function)
        if f is None:
            raise RuntimeError(f"{self.info.path.name}: its binary does not export {function}")
        return f

    def fn(self, function: str):
        """A raw FMI function (for ``modelexchange.py``); RuntimeError if the binary lacks it."""
        return self._need(function)

    # logging callbacks (called from C; only on FMU messages)
    def _log2(self, env, instance, status, category, message):
        self.messages.append(f"[{status_text(status)}] {_text(message)}")

    def _log3(self, env, status, category, message):
        self.messages.append(f"[{status_text(status)}] {_text(message)}")

    def last_message(self) -> str:
        return self.messages[-1] if self.messages else ""

    # --- status ---------------------------------------------------------------------------------
    def mark(self, status: int) -> int:
        """Record what a call's status means for this instance; returns the status."""
        if status == WARNING:
            self.warnings += 1
        elif status == ERROR and self.health < ERROR:
            self.health = ERROR
        elif status == FATAL:
            self.health = FATAL
        return status

    @property
    def usable(self) -> bool:
        return self.health == OK

    def call(self, function: str, *args) -> int:
        """A slow-path call: its status, marked."""
        if not self.usable:
            return ERROR
        return self.mark(self._need(function)(self.component, *args))

    def _check(self, function: str, *args) -> int:
        status = self.call(function, *args)
        if status > WARNING:
            raise FmiCallError(function, status, self.last_message())
        return status

    # --- slow path ------------------------------------------------------------------------------
    def _type(self, sig: Signal) -> FmiType:
        if sig.fmi is None:
            raise TypeError(f"{sig.name}: type {sig.type} is not an FMI {self.major} type")
        if sig.fmi.name == "Clock":
            raise TypeError(f"{sig.name}: Clock variables are not set or read by the runtime")
        return sig.fmi

    def _prefix(self) -> str:
        return "fmi2" if self.major == 2 else "fmi3"

    def set_value(self, sig: Signal, values: Any) -> int:
        """Set a variable of any type; returns the FMU's status (marked). TypeError for a Clock."""
        t = self._type(sig)
        flat = np.asarray(values, dtype=object).reshape(-1).tolist()
        vr = (ctypes.c_uint * len(sig.vrs))(*sig.vrs)
        f = f"{self._prefix()}Set{t.api}"
        if t.name == "Binary":
            blobs = [ctypes.create_string_buffer(bytes(b), max(len(b), 1)) for b in flat]
            sizes = (ctypes.c_size_t * len(flat))(*[len(b) for b in flat])
            ptrs = (ctypes.c_void_p * len(flat))(*[ctypes.addressof(b) for b in blobs])
            return self.call(f, vr, len(sig.vrs), sizes, ptrs, len(flat))
        if t.name == "String":
            arr = (ctypes.c_char_p * len(flat))(*[str(v).encode() for v in flat])
        elif t.name == "Boolean":
            arr = (t.ctype * len(flat))(*[bool(v) for v in flat])
        elif t.slot == "f":
            arr = (t.ctype * len(flat))(*[float(v) for v in flat])
        else:
            arr = (t.ctype * len(flat))(*[int(v) for v in flat])
        if self.major == 2:
            return self.call(f, vr, len(sig.vrs), arr)
        return self.call(f, vr, len(sig.vrs), arr, len(flat))

    def get_value(self, sig: Signal) -> np.ndarray:
        """A variable's value in its natural dtype; FmiCallError when the FMU refuses."""
        t = self._type(sig)
        n = sig.size
        vr = (ctypes.c_uint * len(sig.vrs))(*sig.vrs)
        f = f"{self._prefix()}Get{t.api}"
        if t.name == "Binary":
            sizes = (ctypes.c_size_t * n)()
            ptrs = (ctypes.c_void_p * n)()
            self._check(f, vr, len(sig.vrs), sizes, ptrs, n)
            return as_array(t, [ctypes.string_at(p, s) if p else b"" for p, s in zip(ptrs, sizes)])
        arr = (t.ctype * n)()
        if self.major == 2:
            self._check(f, vr, len(sig.vrs), arr)
        else:
            self._check(f, vr, len(sig.vrs), arr, n)
        if t.name == "String":
            return as_array(t, [_text(v or b"") for v in arr])
        return as_array(t, [bool(v) for v in arr] if t.name == "Boolean" else list(arr))

    def initialize(self, start: dict[str, np.ndarray]) -> None:
        """Start values (parameters and inputs), then initialization mode, at t = 0."""
        if self.major == 2:
            self._check("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
        for name, value in start.items():
            status = self.set_value(self.info.signals[name], value)
            if status > WARNING:
                raise FmiCallError(f"setting {name}", status, self.last_message())
        if self.major == 2:
            self._check("fmi2EnterInitializationMode")
            self._check("fmi2ExitInitializationMode")
        else:
            self._check("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0)
            self._check("fmi3ExitInitializationMode")
        self.initialized = True

    # --- FMU state (undoing a refused parameter batch) -----------------------------------------------
    def can_save_state(self) -> bool:
        return self.info.can("canGetAndSetFMUstate")

    def save_state(self) -> ctypes.c_void_p | None:
        """The FMU's state now (fmiXGetFMUState), or None when it does not offer or refuses it."""
        if not self.can_save_state() or not self.usable:
            return None
        state = ctypes.c_void_p()
        name = "fmi2GetFMUstate" if self.major == 2 else "fmi3GetFMUState"
        return state if self.call(name, ctypes.byref(state)) <= WARNING else None

    def restore_state(self, state: ctypes.c_void_p) -> bool:
        """Back to a saved state: allowed after an error (the standard's way out of it); True when
        the FMU is usable again."""
        if self.health == FATAL:
            return False
        name = "fmi2SetFMUstate" if self.major == 2 else "fmi3SetFMUState"
        status = self._need(name)(self.component, state)
        if status <= WARNING:
            self.health = OK
            return True
        self.mark(status)
        return False

    def free_state(self, state: ctypes.c_void_p) -> None:
        if self.health == FATAL:
            return
        name = "fmi2FreeFMUstate" if self.major == 2 else "fmi3FreeFMUState"
        self._need(name)(self.component, ctypes.byref(state))

    # --- fast path ------------------------------------------------------------------------------
    def bind_get(self, vrs: list[int], values) -> partial:
        """A no-argument call that reads Float64/Real ``vrs`` into ``values`` (a ctypes double
        array); returns the status."""
        return self.bind_typed("Get", self._float64(), vrs, values)

    def bind_set(self, vrs: list[int], values) -> partial:
        """A no-argument call that sets ``values`` (a ctypes double array) into ``vrs``; returns status."""
        return self.bind_typed("Set", self._float64(), vrs, values)

    def _float64(self) -> FmiType:
        from zerog_fmu.runtime.fmitypes import fmi_type

        t = fmi_type(self.major, "Real" if self.major == 2 else "Float64")
        assert t is not None
        return t

    def _bound(self, function: str) -> partial:
        """``function`` without argument conversion (``fmiapi.Library.unchecked``), its first
        argument the instance: the caller passes the others as ctypes objects of the prototype's
        types (arrays for pointers, c_size_t). The get and set calls only: a doStep's time would
        be a new c_double each step, no cheaper than ctypes' own conversion."""
        f = self.lib.unchecked(function)
        if f is None:
            raise RuntimeError(f"{self.info.path.name}: its binary does not export {function}")
        instance = ctypes.c_void_p(self.component)
        self._keep.append(instance)
        return partial(f, instance)

    def bind_typed(self, direction: str, t: FmiType, vrs: list[int], values) -> partial:
        """``fmiX<direction><t.api>`` on ``vrs`` and the ctypes array ``values`` of ``t.ctype``."""
        if getattr(values, "_type_", None) is not t.ctype:  # the call converts nothing: check it here
            raise TypeError(f"{self.name}: {direction}{t.api} needs a ctypes array of {t.ctype.__name__}")
        vr = (ctypes.c_uint * len(vrs))(*vrs)
        n_vr, n_values = ctypes.c_size_t(len(vrs)), ctypes.c_size_t(len(values))
        self._keep += [vr, values, n_vr, n_values]
        f = self._bound(f"{self._prefix()}{direction}{t.api}")
        if self.major == 2:
            return partial(f, vr, n_vr, values)
        return partial(f, vr, n_vr, values, n_values)

    def bind_step(self, h: float) -> tuple[Callable[..., int], tuple]:
        """``(do, args)``: ``do(t, *args)`` does one communication step of ``h`` from ``t`` and
        returns its status; ``TERMINATE`` when the FMU asks to end the simulation (FMI 3.0
        ``terminateSimulation``), ``DISCARD`` when it returned early (FMI 3.0 ``earlyReturn``)."""
        if self.major == 2:
            return partial(self._need("fmi2DoStep"), self.component), (h, 1)
        flags: list[Any] = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]
        refs = tuple(ctypes.byref(f) for f in flags)
        do = partial(self._need("fmi3DoStep"), self.component)
        terminate, early = flags[1], flags[2]
        self._keep += flags

        def step3(t, _h, _flag, _do=do, _r=refs, _term=terminate, _early=early):
            status = _do(t, _h, True, *_r)
            if _term.value and status <= DISCARD:
                return TERMINATE
            if _early.value and status <= WARNING:
                return DISCARD
            return status

        self.last_successful = flags[3]
        return step3, (h, True)

    def terminate_requested(self) -> bool:
        """After ``fmi2DoStep`` returned discard: does the FMU ask to end (fmi2Terminated)?"""
        if self.major != 2 or self.health != OK:
            return False
        value = ctypes.c_int()
        f = self.lib.fn("fmi2GetBooleanStatus")
        if f is None:
            return False
        return f(self.component, FMI2_TERMINATED, ctypes.byref(value)) <= WARNING and bool(value.value)

    def last_successful_time(self) -> float | None:
        """After a discarded step: up to when the FMU computed (None when it does not say)."""
        if self.major == 3:
            ls = getattr(self, "last_successful", None)
            return float(ls.value) if ls is not None else None
        value = ctypes.c_double()
        f = self.lib.fn("fmi2GetRealStatus")
        if f is None or self.health != OK:
            return None
        return (
            float(value.value)
            if f(self.component, FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(value)) <= WARNING
            else None
        )

    # --- end ------------------------------------------------------------------------------------------
    def close(self) -> None:
        """Only the calls the instance's state allows: terminate (initialised and healthy), free
        (not after fatal); the library is unloaded once, by us."""
        if getattr(self, "lib", None) is None:
            return
        if self.health == FATAL:  # no call for any instance of this FMU; its library stays loaded
            self.lib = None  # type: ignore[assignment]
            shutil.rmtree(self._dir, ignore_errors=True)
            return
        p = self._prefix()
        if self.health == OK and self.initialized and not self.terminated:
            self.mark(self._need(f"{p}Terminate")(self.component))
            self.terminated = True
        if self.health != FATAL and self.component:
            self._need(f"{p}FreeInstance")(self.component)
            self.component = None
        self.lib.unload()
        self.lib = None  # type: ignore[assignment]
        shutil.rmtree(self._dir, ignore_errors=True)


def _text(message) -> str:
    if isinstance(message, bytes):
        return message.decode("utf-8", "replace")
    return str(message)
