"""The integrator of continuous blocks (blocks.core.integrate): a large derivative is one function
that the stages after the first call, the same results bit for bit as every stage written out."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import zerog_fmu.blocks.core as core
from zerog_fmu.blocks.core import Block, Context, Param, Signals, State, integrate

WIDTH = 4


class Chain(Block):
    """x' = a chain of ``depth`` nonlinear operations on x, u, the parameter ``a``, a constant
    parameter ``c`` and the step index k: large enough for a stage function at depth 40."""

    continuous = True
    inputs = {"u": WIDTH}
    outputs = {"y": WIDTH}
    params = {"a": Param(0.5), "c": Param(np.array([1.0, 0.0, -2.0, 3.0]))}
    states = {"x": State(WIDTH)}
    depth = 40

    def output(self, ctx, x, u, p):
        return {"y": x.x}

    def derivative(self, ctx, x, u, p):
        v = x.x
        for i in range(self.depth):
            v = ca.sin(v * p.a + u.u) * p.c + ca.cos(v[::-1]) / (1 + v * v) + 1e-3 * i * ctx.k
        return {"x": v - x.x}


def step_function(block: Block, method: str = "rk4", substeps: int = 3) -> ca.Function:
    x, u, a, k = ca.SX.sym("x", WIDTH), ca.SX.sym("u", WIDTH), ca.SX.sym("a"), ca.SX.sym("k")
    ctx = Context(0.01, k, 0.01 * k, method, substeps)
    p = Signals({"a": a, "c": ca.SX(ca.DM(block.p["c"]))}, "parameter")
    xn = integrate(block, ctx, Signals({"x": x}, "state"), Signals({"u": u}, "input"), p)
    return ca.Function("step", [x, u, a, k], [xn["x"]])


def calls(f: ca.Function) -> int:
    return sum(f.instruction_id(i) == ca.OP_CALL for i in range(f.n_instructions()))


@pytest.mark.parametrize("method, substeps, stages", [("rk4", 3, 12), ("rk4", 1, 4), ("euler", 5, 5)])
def test_a_large_derivative_is_called_with_the_bits_of_the_inline_stages(
    monkeypatch, method, substeps, stages
):
    called = step_function(Chain(), method, substeps)
    monkeypatch.setattr(core, "STAGE_CALL_MIN_OPERATIONS", 10**9)
    inline = step_function(Chain(), method, substeps)
    assert calls(called) == stages - 1 and calls(inline) == 0  # the first stage stays inline
    assert called.n_instructions() < inline.n_instructions() / 2
    rng = np.random.default_rng(3)
    for _ in range(20):
        args = (
            rng.normal(size=WIDTH),
            rng.normal(size=WIDTH),
            rng.uniform(0.1, 2),
            float(rng.integers(0, 10**6)),
        )
        assert np.asarray(called(*args)).tobytes() == np.asarray(inline(*args)).tobytes()


def test_the_called_stage_survives_code_generation(tmp_path):
    """The C of the step holds the stage function once, called from the step (and each result of
    the generated code is the function's, checked in the FMU tests)."""
    f = step_function(Chain())
    cg = ca.CodeGenerator("step.c")
    cg.add(f)
    cg.generate(str(tmp_path) + "/")
    text = (tmp_path / "step.c").read_text()
    assert text.count("static int casadi_f1(") == 1  # the stage, once
    assert text.count("if (casadi_f1(arg") == 11  # called by the step at stages 2-12


def test_small_or_single_evaluations_stay_inline():
    small = Chain()
    small.depth = 2
    assert calls(step_function(small)) == 0
    assert calls(step_function(Chain(), "euler", 1)) == 0  # evaluated once a step


def test_a_derivative_of_other_symbols_stays_inline():
    """A derivative that reads a symbol the stage function cannot take (not the state, inputs,
    parameters or step index) is written out as before, not refused."""
    outside = ca.SX.sym("outside")

    class Captures(Chain):
        def derivative(self, ctx, x, u, p):
            return {"x": super().derivative(ctx, x, u, p)["x"] * outside}

    x, u, a, k = ca.SX.sym("x", WIDTH), ca.SX.sym("u", WIDTH), ca.SX.sym("a"), ca.SX.sym("k")
    block = Captures()
    ctx = Context(0.01, k, 0.01 * k, "rk4", 3)
    p = Signals({"a": a, "c": ca.SX(ca.DM(block.p["c"]))}, "parameter")
    xn = integrate(block, ctx, Signals({"x": x}, "state"), Signals({"u": u}, "input"), p)["x"]
    f = ca.Function("step", [x, u, a, k, outside], [xn])
    assert calls(f) == 0 and f.n_instructions() > 1000


def test_a_parameter_casadi_rewrites_written_out_differs_in_the_last_bits_only(monkeypatch):
    """a = 1/tau: written out, CasADi's simplification on the fly turns v * (1/tau) into v / tau
    in the later stages, which the called stage (seeing a symbol) does not; both are the
    derivative as written to rounding (a below 0.2: the chain contracts, so that a rounding
    difference stays one)."""
    tau = ca.SX.sym("tau")

    def step(threshold: int) -> ca.Function:
        monkeypatch.setattr(core, "STAGE_CALL_MIN_OPERATIONS", threshold)
        x, u, k = ca.SX.sym("x", WIDTH), ca.SX.sym("u", WIDTH), ca.SX.sym("k")
        block = Chain()
        p = Signals({"a": 1 / tau, "c": ca.SX(ca.DM(block.p["c"]))}, "parameter")
        ctx = Context(0.01, k, 0.01 * k, "rk4", 3)
        xn = integrate(block, ctx, Signals({"x": x}, "state"), Signals({"u": u}, "input"), p)["x"]
        return ca.Function("step", [x, u, tau, k], [xn])

    called, inline = step(400), step(10**9)
    assert calls(called) == 11
    rng = np.random.default_rng(5)
    for _ in range(50):
        args = (rng.normal(size=WIDTH), rng.normal(size=WIDTH), rng.uniform(5, 10), 7.0)
        np.testing.assert_allclose(
            np.asarray(called(*args)), np.asarray(inline(*args)), rtol=1e-13, atol=1e-15
        )


def test_the_shipped_robot_steps_bit_for_bit_as_written_out(monkeypatch):
    """diagrams/plant.yaml (TitanPlant, RK4 over 3 sub-steps: 11 calls) over 300 steps of valve
    commands and a push: every output the same bytes as with its stages written out."""
    from zerog_fmu.compiler.assemble import compile_diagram
    from zerog_fmu.compiler.simulate import simulate_model

    plant = Path(__file__).resolve().parents[2] / "diagrams" / "plant.yaml"
    inputs = {
        "u": lambda t: np.outer(np.sin(7 * np.asarray(t)), [0.3, -0.2, 0.25, 0.4, -0.5, 0.6]).squeeze(),
        "fe": lambda t: np.outer(np.asarray(t) > 0.1, [20.0, -10.0, 5.0, 1.0, -2.0, 0.5]).squeeze(),
    }
    runs = []
    for threshold in (core.STAGE_CALL_MIN_OPERATIONS, 10**9):
        monkeypatch.setattr(core, "STAGE_CALL_MIN_OPERATIONS", threshold)
        model = compile_diagram(plant)
        runs.append((calls(model.update), simulate_model(model, 0.3, inputs)))
    (n_called, called), (n_inline, inline) = runs
    assert n_called == 11 and n_inline == 0
    assert called.outputs.keys() == inline.outputs.keys()
    for name, values in called.outputs.items():
        assert values.tobytes() == inline.outputs[name].tobytes(), name
