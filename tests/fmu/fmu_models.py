"""Hand-built Models for the FMU tests, and their reference: the same CasADi functions
evaluated numerically in Python, step by step (y_k = output(x_k, u_k, p, k),
x_{k+1} = update(x_k, u_k, p, k), x_0 = initial(p))."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from zerog_fmu.compiler.model import Model, Variable

H = 1e-3


def twostate_model(name: str = "twostate", gain: float = 1.5, offset: float = 0.0) -> Model:
    """Two states, a vector input u (2) and a scalar input w, a feed-through output y (2) and a
    state-only output z; a tunable matrix A (2x2, row-major), a tunable gain g, a fixed initial
    state x_init (x_init[1] in [0, 1], x_init[2] in [-1, 0]) and a fixed coefficient c.

        x_0 = c x_init,  x_{k+1} = A x_k + 0.1 [sin u1, w u2]
        y = g (x + tanh u) + [sin(w t), 0],  z = x1^2 + exp(-c) x2
    """
    x, u, p, k = ca.SX.sym("x", 2), ca.SX.sym("u", 3), ca.SX.sym("p", 8), ca.SX.sym("k")
    a_mat = ca.reshape(p[0:4], 2, 2).T  # row-major
    g, x_init, c = p[4], p[5:7], p[7]
    uu, w, t = u[0:2], u[2], k * H
    y = (
        g * (x + ca.tanh(uu)) + ca.vertcat(ca.sin(w * t), 0) + offset
    )  # offset: a constant baked into the code
    z = x[0] ** 2 + ca.exp(-c) * x[1]
    x_next = ca.mtimes(a_mat, x) + 0.1 * ca.vertcat(ca.sin(uu[0]), w * uu[1])
    a0 = np.array([[0.9, 0.1], [-0.2, 0.8]])
    return Model(
        name=name,
        description="two-state test system with feed-through",
        step=H,
        inputs=[
            Variable("u", "input", (2,), 0, np.zeros(2), "continuous", "N", "force input"),
            Variable("w", "input", (), 2, np.array(0.5), "continuous", "rad/s", "frequency"),
        ],
        outputs=[
            Variable(
                "y",
                "output",
                (2,),
                0,
                variability="discrete",
                unit="N, N m",
                description="feed-through output",
            ),
            Variable("z", "output", (), 2, variability="discrete", description="state-only output"),
        ],
        parameters=[
            Variable(
                "A",
                "parameter",
                (2, 2),
                0,
                a0,
                "tunable",
                "",
                "state matrix",
                np.full((2, 2), -0.99),
                np.full((2, 2), 0.99),
                group="dyn",
            ),
            Variable(
                "g",
                "parameter",
                (),
                4,
                np.array(gain),
                "tunable",
                "1",
                "output gain",
                np.array(0.0),
                np.array(10.0),
            ),
            Variable(
                "x_init",
                "parameter",
                (2,),
                5,
                np.array([0.3, -0.2]),
                "fixed",
                "m",
                "initial state direction",
                np.array([0.0, -1.0]),  # element bounds that differ: FMI 3.0 declares the loosest
                np.array([1.0, 0.0]),
            ),
            Variable(
                "c", "parameter", (), 7, np.array(2.0), "fixed", "", "initial state scale", np.array(0.0)
            ),
        ],
        state_names=["x[1]", "x[2]"],
        initial=ca.Function("initial", [p], [c * x_init]),
        output=ca.Function("output", [x, u, p, k], [ca.vertcat(y, z)]),
        update=ca.Function("update", [x, u, p, k], [x_next]),
        dependencies={"y": ["u", "w"], "z": []},
        source_digest=f"tests/fmu/fmu_models.py:{name}:{gain}:{offset}",
    )


def clock_model() -> Model:
    """No inputs: x_{k+1} = x_k + a h, y = x + t (t = k h), x_0 = 0; a tunable."""
    x, u, p, k = ca.SX.sym("x", 1), ca.SX.sym("u", 0), ca.SX.sym("p", 1), ca.SX.sym("k")
    return Model(
        name="clock",
        description="integrates a rate; no inputs",
        step=H,
        inputs=[],
        outputs=[Variable("y", "output", (), 0, unit="s")],
        parameters=[Variable("a", "parameter", (), 0, np.array(1.0), "tunable", "1", "rate")],
        state_names=["x"],
        initial=ca.Function("initial", [p], [ca.DM.zeros(1)]),
        output=ca.Function("output", [x, u, p, k], [x + k * H]),
        update=ca.Function("update", [x, u, p, k], [x + p[0] * H]),
        dependencies={"y": []},
        source_digest="tests/fmu/fmu_models.py:clock",
    )


def gain_model() -> Model:
    """No states: y = K u with a fixed 2x3 matrix K (row-major)."""
    x, u, p, k = ca.SX.sym("x", 0), ca.SX.sym("u", 3), ca.SX.sym("p", 6), ca.SX.sym("k")
    kmat = ca.reshape(p, 3, 2).T
    return Model(
        name="gain",
        description="a static matrix gain",
        step=0.01,
        inputs=[Variable("u", "input", (3,), 0, np.zeros(3))],
        outputs=[Variable("y", "output", (2,), 0)],
        parameters=[Variable("K", "parameter", (2, 3), 0, np.arange(6.0).reshape(2, 3), "fixed")],
        state_names=[],
        initial=ca.Function("initial", [p], [ca.DM.zeros(0, 1)]),
        output=ca.Function("output", [x, u, p, k], [ca.mtimes(kmat, u)]),
        update=ca.Function("update", [x, u, p, k], [ca.DM.zeros(0, 1)]),
        dependencies={"y": ["u"]},
        source_digest="tests/fmu/fmu_models.py:gain",
    )


def twostate_inputs(n: int) -> np.ndarray:
    """A deterministic input sequence (n, 3) for twostate: u1, u2, w at steps 0..n-1."""
    k = np.arange(n)
    return np.column_stack([np.sin(0.01 * k), np.cos(0.003 * k), 0.5 + 0.1 * np.sin(0.002 * k)])


def reference_run(
    model: Model, inputs: np.ndarray, params: np.ndarray | None = None, changes=None, sample: str = "before"
) -> np.ndarray:
    """Outputs (n, ny) of the reference with inputs[k] applied at step k; ``changes`` maps a step
    index to a parameter vector that holds from that step on.

    ``sample="before"``: row k is y_k = output(x_k, u_k, p, k) (outputs read after setting the
    inputs); ``"after"``: row 0 is y_0, row k >= 1 is output(x_k, u_{k-1}, p, k) (outputs read
    after doStep, before the next inputs are set: what fmpy.simulate_fmu records)."""
    p = model.default_parameters() if params is None else np.asarray(params, float)
    x = np.asarray(model.initial(p)).reshape(-1)
    changes = changes or {}
    ys = []
    for k, u in enumerate(inputs):
        if k in changes:
            p = np.asarray(changes[k], float)
        if sample == "before" or k == 0:
            ys.append(np.asarray(model.output(x, u, p, float(k))).reshape(-1))
        x = np.asarray(model.update(x, u, p, float(k))).reshape(-1)
        if sample == "after" and k + 1 < len(inputs):
            ys.append(np.asarray(model.output(x, u, p, float(k + 1))).reshape(-1))
    return np.array(ys)


def growth_model() -> Model:
    """x_{k+1} = r x_k (r tunable, unbounded), x_0 = x0; outputs y = x and s = sqrt(x - 2):
    with the defaults s is not finite (sqrt of -1) and x overflows to inf at the second step."""
    x, u, p, k = ca.SX.sym("x", 1), ca.SX.sym("u", 0), ca.SX.sym("p", 2), ca.SX.sym("k")
    return Model(
        name="growth",
        description="overflows on purpose",
        step=H,
        inputs=[],
        outputs=[Variable("y", "output", (), 0), Variable("s", "output", (), 1)],
        parameters=[
            Variable("r", "parameter", (), 0, np.array(1e200), "tunable"),
            Variable("x0", "parameter", (), 1, np.array(1.0), "fixed"),
        ],
        state_names=["x"],
        initial=ca.Function("initial", [p], [p[1]]),
        output=ca.Function("output", [x, u, p, k], [ca.vertcat(x, ca.sqrt(x - 2))]),
        update=ca.Function("update", [x, u, p, k], [p[0] * x]),
        dependencies={"y": [], "s": []},
        source_digest="tests/fmu/fmu_models.py:growth",
    )


MODELS = {"twostate": twostate_model, "clock": clock_model, "gain": gain_model, "growth": growth_model}


# A six-joint adaptive controller, seed (1.8)-(1.9), written in the diagram language: a stand-in
# for the master diagram in the FMU tests and the benchmark.
JOINT_YAML = """
diagram: joint
description: adaptive backstepping control of one hydraulic joint, seed (1.8)-(1.9)
step: 1 ms
parameters:
  K1_min: {value: 400, min: 0, tunable: true, unit: N m s/rad}
  K1_max: {value: 800, min: 0, tunable: true, unit: N m s/rad}
  K2: {value: 150, min: 0, tunable: true, unit: 1/s}
inputs: {wd: 1, wd_dot: 1, w: 1, tau_ext: 1, tau_g: 1, tauI: 1, enable: 1, adapt: 1, compensate: 1, rest: 1}
outputs: {u: 1, tauId: 1}
blocks:
  vl: {type: AdaptiveVelocityLoop, params: {K1_min: K1_min, K1_max: K1_max}}
  fd: {type: FilteredDerivative}
  tl: {type: AdaptiveTorqueLoop, params: {K2: K2}}
  k1_end: {type: Terminator}
  vl_end: {type: Terminator, params: {width: 4}}
  tl_end: {type: Terminator, params: {width: 3}}
connections:
  - wd -> vl.wd
  - wd_dot -> vl.wd_dot
  - w -> vl.w, tl.w
  - tau_ext -> vl.tau_ext
  - tau_g -> vl.tau_g
  - enable -> vl.enable, tl.enable
  - adapt -> vl.adapt, tl.adapt
  - compensate -> vl.compensate
  - rest -> vl.rest
  - tauI -> tl.tauI
  - vl.tauId -> fd.u, tl.tauId, tauId
  - fd.y -> tl.tauId_dot
  - tl.u -> u
  - vl.K1 -> k1_end.u
  - vl.estimates -> vl_end.u
  - tl.estimates -> tl_end.u
"""

MASTER6_YAML = """
diagram: master6
description: six adaptive joint controllers, a stand-in for the master
step: 1 ms
inputs: {wd: 6, wd_dot: 6, w: 6, tau_ext: 6, tau_g: 6, tauI: 6, enable: 6, adapt: 6, compensate: 6, rest: 6}
outputs: {u: 6, tauId: 6}
blocks:
  joints:
    type: subsystem
    diagram: joint.yaml
    count: 6
    names: [azimuth, shoulder, elbow, pitch, yaw, wrist]
    params: {K1_min: [600, 800, 500, 200, 200, 100]}
connections:
  - wd -> joints.wd
  - wd_dot -> joints.wd_dot
  - w -> joints.w
  - tau_ext -> joints.tau_ext
  - tau_g -> joints.tau_g
  - tauI -> joints.tauI
  - enable -> joints.enable
  - adapt -> joints.adapt
  - compensate -> joints.compensate
  - rest -> joints.rest
  - joints.u -> u
  - joints.tauId -> tauId
"""


def write_master6(folder) -> Path:
    """Write joint.yaml and master6.yaml into ``folder``; returns the master's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "joint.yaml").write_text(JOINT_YAML.lstrip())
    (folder / "master6.yaml").write_text(MASTER6_YAML.lstrip())
    return folder / "master6.yaml"


def master6_inputs(n: int, h: float = H) -> np.ndarray:
    """Joint-like signals (n, 60): wd, wd_dot, w, tau_ext, tau_g, tauI per joint; switches on, the
    rest switch on for a stretch of each joint's period (its other path of the velocity loop)."""
    t = np.arange(n)[:, None] * h
    j = np.arange(6)[None, :]
    wd = 0.2 * np.sin(t * (1 + 0.1 * j))
    wd_dot = 0.2 * (1 + 0.1 * j) * np.cos(t * (1 + 0.1 * j))
    w = wd + 0.01 * np.sin(7 * t + j)
    tau_ext = 5 * np.sin(3 * t + j)
    tau_g = 100.0 + 0 * t + 10 * j
    tau_i = 50 * np.sin(2 * t + j)
    ones = np.ones((n, 6))
    rest = (np.sin(0.9 * t + j) > 0.7).astype(float)
    return np.hstack([wd, wd_dot, w, tau_ext, tau_g, tau_i, ones, ones, ones, rest])
