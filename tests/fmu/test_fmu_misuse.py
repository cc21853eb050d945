"""Misuse through ctypes (issue 3, item 5): every refused call returns fmi2Error/fmi3Error, logs a
message naming what is wrong, changes nothing, and never crashes the process."""

from __future__ import annotations

import ctypes as C

import numpy as np
import pytest

from .fmu_harness import Instance, vr_of
from .fmu_models import growth_model, twostate_model

ERROR = 3


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmi(request) -> int:
    return request.param


@pytest.fixture
def inst(unpacked, fmi):
    i = Instance(unpacked("twostate", fmi))
    yield i
    i.free()


def fn_name(inst: Instance, short: str) -> str:
    names = {
        "GetFloat64": {2: "fmi2GetReal", 3: "fmi3GetFloat64"},
        "SetFloat64": {2: "fmi2SetReal", 3: "fmi3SetFloat64"},
    }
    return names[short][inst.version] if short in names else f"fmi{inst.version}{short}"


def refused(inst: Instance, status: int, message: str) -> None:
    assert status == ERROR
    assert inst.messages[-1][0] == ERROR and inst.messages[-1][1] == "logStatusError"
    assert inst.last == message


def vr(inst: Instance, name: str) -> int:
    """FMI 2.0: the element's reference; FMI 3.0: the variable's (``u[2]`` -> ``u``)."""
    return vr_of(inst.md, name if inst.version == 2 else name.split("[")[0])


def outputs(inst: Instance) -> np.ndarray:
    names = ["y[1]", "y[2]", "z"] if inst.version == 2 else ["y", "z"]
    status, values = inst.get([vr(inst, n) for n in names], 3)
    assert status == 0, inst.last
    return values


def current_time(inst: Instance) -> float:
    if inst.version == 3:
        status, t = inst.get([0], 1)
        assert status == 0
        return t[0]
    t = C.c_double()
    assert inst.lib.fmi2GetRealStatus(inst.c, 2, C.byref(t)) == 0  # fmi2LastSuccessfulTime
    return t.value


# --- calls in the wrong state ------------------------------------------------------------------


def test_wrong_state_calls_are_refused_and_harmless(inst):
    refused(inst, inst.step(0.0, 1e-3), f"fmi{inst.version}DoStep: not allowed in the instantiated state")
    status, _ = inst.get([vr(inst, "z")], 1)
    refused(inst, status, f"{fn_name(inst, 'GetFloat64')}: not allowed in the instantiated state")
    inst.init()  # the refused calls changed nothing: the normal sequence still works
    refused(inst, inst.exit_init(), f"fmi{inst.version}ExitInitializationMode: not allowed in step mode")
    refused(
        inst,
        inst.enter_init(),
        f"fmi{inst.version}EnterInitializationMode: not allowed in step mode"
        if inst.version == 3
        else "fmi2SetupExperiment: not allowed in step mode",
    )
    assert inst.step(0.0, 1e-3) == 0
    assert inst.fn("Terminate")(inst.c) == 0
    refused(
        inst,
        inst.set([vr(inst, "g")], [1.0]),
        f"{fn_name(inst, 'SetFloat64')}: not allowed in the terminated state",
    )
    refused(inst, inst.step(1e-3, 1e-3), f"fmi{inst.version}DoStep: not allowed in the terminated state")
    assert inst.fn("Reset")(inst.c) == 0
    inst.init()
    assert inst.step(0.0, 1e-3) == 0


# --- bad values --------------------------------------------------------------------------------


def test_nan_input_is_refused_and_the_inputs_stay(inst):
    inst.init()
    before = outputs(inst)
    bad = [0.25, np.nan]
    status = inst.set([vr(inst, "u[1]"), vr(inst, "u[2]")] if inst.version == 2 else [vr(inst, "u")], bad)
    refused(inst, status, f"{fn_name(inst, 'SetFloat64')}: u[2] must be finite, got nan")
    np.testing.assert_array_equal(outputs(inst), before)  # u[1] = 0.25 was not applied either


def test_infinite_parameter_is_refused(inst):
    inst.init()
    refused(
        inst, inst.set([vr(inst, "g")], [np.inf]), f"{fn_name(inst, 'SetFloat64')}: g must be finite, got inf"
    )
    refused(
        inst,
        inst.set([vr(inst, "g")], [-np.inf]),
        f"{fn_name(inst, 'SetFloat64')}: g must be finite, got -inf",
    )


@pytest.mark.parametrize(
    "name, value",
    [
        ("A", [[0.9, 5.0], [0.0, 0.0]]),
        ("A", [[0.9, 0.0], [-1.5, 0.0]]),
        ("g", -1.0),
        ("g", 10.5),
        ("c", -0.1),
    ],
)
def test_out_of_bounds_parameter_is_refused_with_the_bound(inst, name, value):
    """The message is the one the Python side (Variable.check) gives for the same value."""
    var = twostate_model().variable(name)
    expected = var.check(value)
    assert expected  # the value is indeed out of bounds
    flat = np.asarray(value, float).reshape(-1)
    if inst.version == 2:
        vrs = [vr(inst, n) for n in var.element_names()]
    else:
        vrs = [vr(inst, name)]
    refused(inst, inst.set(vrs, flat), f"{fn_name(inst, 'SetFloat64')}: {expected}")


def test_setting_outputs_and_time_is_refused(inst):
    inst.init()
    out = "y[1]" if inst.version == 2 else "y"
    n = 1 if inst.version == 2 else 2
    refused(
        inst,
        inst.set([vr(inst, out)], np.zeros(n)),
        f"{fn_name(inst, 'SetFloat64')}: {out} is an output; it cannot be set",
    )
    if inst.version == 3:
        refused(
            inst, inst.set([0], [1.0]), "fmi3SetFloat64: time is the independent variable; it cannot be set"
        )
    else:  # FMI 2.0 declares no time variable
        refused(inst, inst.set([0], [1.0]), "fmi2SetReal: unknown value reference 0")


# --- unknown references, null pointers ---------------------------------------------------------


def test_unknown_value_reference(inst):
    inst.init()
    status, _ = inst.get([999], 1)
    refused(inst, status, f"{fn_name(inst, 'GetFloat64')}: unknown value reference 999")
    refused(inst, inst.set([999], [0.0]), f"{fn_name(inst, 'SetFloat64')}: unknown value reference 999")


def test_fmi3_addresses_arrays_by_their_first_reference(unpacked):
    inst = Instance(unpacked("twostate", 3))
    inst.init()
    u = vr_of(inst.md, "u")
    status, _ = inst.get([u + 1], 1)
    refused(
        inst, status, f"fmi3GetFloat64: unknown value reference {u + 1} (the array u has value reference {u})"
    )
    status, _ = inst.get([u], 3)
    refused(inst, status, "fmi3GetFloat64: nValues is 3, but the value references hold 2 values")
    out = (C.c_int32 * 2)()
    vrs = (C.c_uint * 1)(u)
    refused(
        inst,
        inst.lib.fmi3GetInt32(inst.c, vrs, 1, out, 2),
        "fmi3GetInt32: value reference 1 (u) is a Float64 variable, not Int32",
    )
    inst.free()


def test_other_types_have_no_variables_fmi2(unpacked):
    inst = Instance(unpacked("twostate", 2))
    inst.init()
    out = (C.c_int * 1)()
    refused(
        inst,
        inst.lib.fmi2GetInteger(inst.c, (C.c_uint * 1)(1), 1, out),
        "fmi2GetInteger: value reference 1 (u) is a Real variable, not Integer",
    )
    refused(
        inst,
        inst.lib.fmi2GetInteger(inst.c, (C.c_uint * 1)(500), 1, out),
        "fmi2GetInteger: unknown value reference 500 (this FMU has no Integer variables)",
    )
    inst.free()


def test_null_pointers(inst):
    inst.init()
    get, set_ = fn_name(inst, "GetFloat64"), fn_name(inst, "SetFloat64")
    vrs = (C.c_uint * 1)(vr(inst, "g"))
    value = (C.c_double * 1)(1.0)
    extra = () if inst.version == 2 else (1,)
    refused(
        inst,
        getattr(inst.lib, get)(inst.c, None, 1, value, *extra),
        f"{get}: the array of value references is NULL",
    )
    refused(inst, getattr(inst.lib, get)(inst.c, vrs, 1, None, *extra), f"{get}: the array of values is NULL")
    refused(
        inst, getattr(inst.lib, set_)(inst.c, vrs, 1, None, *extra), f"{set_}: the array of values is NULL"
    )
    state_fn = "GetFMUstate" if inst.version == 2 else "GetFMUState"
    refused(
        inst,
        inst.fn(state_fn)(inst.c, None),
        f"fmi{inst.version}{state_fn}: the pointer to the FMU state is NULL",
    )
    set_state = "SetFMUstate" if inst.version == 2 else "SetFMUState"
    refused(inst, inst.fn(set_state)(inst.c, None), f"fmi{inst.version}{set_state}: the FMU state is NULL")
    # a NULL instance cannot log, but it is an error, not a crash
    assert inst.fn("DoStep").argtypes[0] is C.c_void_p
    assert inst.fn("ExitInitializationMode")(None) == ERROR
    assert inst.fn("Terminate")(None) == ERROR
    assert getattr(inst.lib, get)(None, vrs, 1, value, *extra) == ERROR


def test_fmi3_do_step_null_outputs(unpacked):
    inst = Instance(unpacked("twostate", 3))
    inst.init()
    flag, last = C.c_bool(), C.c_double()
    refused(
        inst,
        inst.lib.fmi3DoStep(inst.c, 0.0, 1e-3, True, None, C.byref(flag), C.byref(flag), C.byref(last)),
        "fmi3DoStep: eventHandlingNeeded is NULL",
    )
    refused(
        inst,
        inst.lib.fmi3DoStep(inst.c, 0.0, 1e-3, True, C.byref(flag), C.byref(flag), C.byref(flag), None),
        "fmi3DoStep: lastSuccessfulTime is NULL",
    )
    inst.free()


# --- stepping ----------------------------------------------------------------------------------


def test_step_size_and_time_must_match_the_model_step(inst):
    inst.init()
    fn = f"fmi{inst.version}DoStep"
    refused(
        inst,
        inst.step(0.0, 1.5e-3),
        f"{fn}: communicationStepSize {1.5e-3:.17g} is not a whole number of model steps of 0.001 s",
    )
    refused(inst, inst.step(0.0, 0.0), f"{fn}: communicationStepSize must be positive, got 0")
    refused(inst, inst.step(0.0, np.nan), f"{fn}: communicationStepSize must be positive, got nan")
    refused(
        inst, inst.step(0.5, 1e-3), f"{fn}: currentCommunicationPoint 0.5 is not the FMU's time 0 (step 0)"
    )
    assert inst.step(0.0, 3e-3) == 0  # three model steps
    refused(
        inst,
        inst.step(0.002, 1e-3),
        f"{fn}: currentCommunicationPoint 0.002 is not the FMU's time {3 * 1e-3:.17g} (step 3)",
    )


def test_start_time_must_be_a_whole_number_of_steps(inst):
    fn = "fmi2SetupExperiment" if inst.version == 2 else "fmi3EnterInitializationMode"
    refused(
        inst,
        inst.enter_init(start=0.0005),
        f"{fn}: startTime 0.00050000000000000001 is not a whole number of model steps of 0.001 s",
    )


def test_non_finite_state_and_output(unpacked, fmi):
    """growth: x_1 = 1e200, x_2 = inf; s = sqrt(x - 2) is nan at x = 1."""
    inst = Instance(unpacked("growth", fmi))
    inst.init()
    y, s = vr_of(inst.md, "y"), vr_of(inst.md, "s")
    get = fn_name(inst, "GetFloat64")
    status, _ = inst.get([s], 1)
    refused(inst, status, f"{get}: output s = nan is not finite at step 0")
    assert inst.step(0.0, 1e-3) == 0
    refused(inst, inst.step(1e-3, 1e-3), f"fmi{fmi}DoStep: the state x became inf at step 1")
    status, values = inst.get([y], 1)  # the failed step kept the last good state and time
    assert status == 0 and values[0] == 1e200
    assert current_time(inst) == 1e-3
    assert inst.set([vr_of(inst.md, "r")], [0.5]) == 0  # a tunable change lets it continue
    assert inst.step(1e-3, 1e-3) == 0
    assert inst.get([y], 1)[1][0] == 0.5e200
    assert growth_model().nx == 1
    inst.free()


# --- instantiation and logging -----------------------------------------------------------------


def test_wrong_token_refuses_to_instantiate(unpacked, fmi):
    folder = unpacked("twostate", fmi)
    good = Instance(folder)
    bad = Instance(folder, token="{00000000-0000-0000-0000-000000000000}")
    assert not bad.c
    word = "GUID" if fmi == 2 else "instantiationToken"
    fn = "fmi2Instantiate" if fmi == 2 else "fmi3InstantiateCoSimulation"
    theirs = good.md.guid
    what = "GUID" if fmi == 2 else "token"
    assert (
        bad.last
        == f"{fn}: the {word} {{00000000-0000-0000-0000-000000000000}} does not match the {what} {theirs} of this FMU"
    )
    good.free()


def test_model_exchange_is_refused(unpacked):
    inst = Instance(unpacked("twostate", 3))
    me = inst.lib.fmi3InstantiateModelExchange(
        b"me", inst.md.guid.encode(), b"", False, True, None, inst._logger
    )
    assert not me
    assert inst.last == "fmi3InstantiateModelExchange: this FMU is for co-simulation only"
    inst.free()


def test_errors_are_logged_even_with_logging_off(unpacked, fmi):
    inst = Instance(unpacked("twostate", fmi), logging=False)
    inst.init()
    assert inst.messages == []  # no event messages with logging off
    refused(
        inst, inst.set([vr(inst, "g")], [np.nan]), f"{fn_name(inst, 'SetFloat64')}: g must be finite, got nan"
    )
    inst.free()
    on = Instance(unpacked("twostate", fmi), logging=True)
    on.init()
    assert [m[1] for m in on.messages] == ["logEvents", "logEvents"]
    assert on.messages[-1][2].endswith("step mode at t = 0")
    cats = (C.c_char_p * 1)(b"logNonsense")
    refused(
        on,
        on.fn("SetDebugLogging")(on.c, 1, 1, cats),
        f'fmi{fmi}SetDebugLogging: unknown log category "logNonsense"; this FMU has logEvents, '
        "logStatusWarning, logStatusError and logAll",
    )
    on.free()


def test_fixed_parameter_refused_after_initialization(inst):
    inst.enter_init()
    assert inst.set([vr(inst, "c")], [1.0]) == 0  # allowed in initialization mode
    assert inst.exit_init() == 0
    name = "x_init[1]" if inst.version == 2 else "x_init"
    values = [0.1] if inst.version == 2 else [0.1, 0.2]
    refused(
        inst,
        inst.set([vr(inst, name)], values),
        f"{fn_name(inst, 'SetFloat64')}: {name} is a fixed parameter; it can be set only before the end of initialization",
    )


def test_bad_serialized_state(unpacked, fmi):
    inst = Instance(unpacked("twostate", fmi))
    other = Instance(unpacked("clock", fmi))
    inst.init()
    other.init()
    status, state = inst.get_state()
    assert status == 0
    status, data = inst.serialize(state)
    assert status == 0
    de = "DeSerializeFMUstate" if fmi == 2 else "DeserializeFMUState"
    status, _ = inst.deserialize(data[:5])
    refused(
        inst,
        status,
        f"fmi{fmi}{de}: size is 5, but a serialized FMU state of this FMU takes {len(data)} bytes",
    )
    corrupt = bytearray(data)
    corrupt[10] ^= 0xFF  # inside the model's token
    status, _ = inst.deserialize(bytes(corrupt))
    refused(inst, status, f"fmi{fmi}{de}: the serialized FMU state was not made by this FMU")
    set_state = "SetFMUstate" if fmi == 2 else "SetFMUState"
    status, foreign = other.get_state()
    refused(inst, inst.set_state(foreign), f"fmi{fmi}{set_state}: the FMU state was not made by this FMU")
    assert other.free_state(foreign) == 0 and inst.free_state(state) == 0
    inst.free()
    other.free()
