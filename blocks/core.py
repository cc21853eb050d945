"""The block API: a block is a small class that declares ports, parameters and states.

A block's equations are written once with CasADi symbols. The compiler assembles all blocks of a
flattened diagram into one step function; that function is evaluated numerically for the Python
reference simulation and generated as C for the FMU, so both run the same math.

Semantics are those of a fixed-step discrete-time diagram (Simulink fixed-step): at step k, with
t = k h,

    y_k     = output(ctx, x_k, u_k, p)        (outputs of every block, in signal order)
    x_{k+1} = update(ctx, x_k, u_k, p)        (discrete blocks), or
    x_{k+1} = x_k + integral of derivative()  (continuous blocks, inputs held over the step,
                                               Euler or RK4 with the diagram's sub-steps)

Example::

    class FirstOrderLag(Block):
        \"\"\"y = x, tau x' = u - x.\"\"\"
        inputs = {"u": 1}
        outputs = {"y": Port(1)}                 # no direct feed-through
        params = {"tau": Param(1.0, bounds=(0, None), unit="s", tunable=True)}
        states = {"x": State(1)}
        continuous = True

        def output(self, ctx, x, u, p):
            return {"y": x.x}

        def derivative(self, ctx, x, u, p):
            return {"x": (u.u - x.x) / p.tau}
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from zerog_fmu.core.values import Rule, problem

Number = float | int
Bound = Number | None

_log = logging.getLogger(__name__)

ANY_SHAPE = "any"


class BlockError(ValueError):
    """A block refused its configuration (a parameter value, a width). The message names the fix."""


@dataclass(frozen=True)
class Port:
    """A vector signal port.

    ``width`` is an int, or the name of a structural parameter whose (integer) value, or length if
    it is a vector, gives the width. ``feedthrough`` (output ports only) is True when the output at
    step k depends on the inputs at step k, False when it depends on state only, or a tuple of the
    input names it depends on.
    """

    width: int | str = 1
    feedthrough: bool | tuple[str, ...] = False
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class Param:
    """A block parameter.

    ``structural`` parameters must be known when the diagram is compiled (they set port widths or
    feed a numeric design such as ``control.c2d``); the others become symbols of the step function
    and, when bound to a diagram parameter, FMU parameters. ``tunable`` says the block's equations
    tolerate a change between two steps. ``shape`` is ``()`` for a scalar, a tuple with ints or
    None (free length) per dimension, or ``"any"``; by default it follows the default value.
    ``kind`` is ``float`` for numbers, or ``str`` for names and file paths (always structural).
    """

    default: Any
    unit: str = ""
    bounds: tuple[Bound, Bound] = (None, None)
    tunable: bool = False
    structural: bool = False
    description: str = ""
    shape: tuple[int | None, ...] | str | None = None
    kind: type = float
    integer: bool = False

    def expected_shape(self) -> tuple[int | None, ...] | str:
        if self.shape is not None:
            return self.shape
        if self.kind is str:
            return ()
        d = np.asarray(self.default, dtype=float)
        return tuple(None for _ in d.shape)

    @property
    def is_structural(self) -> bool:
        return self.structural or self.kind is str


@dataclass(frozen=True)
class State:
    """A state vector with its initial value: a number, a list, or the name of a parameter."""

    width: int | str = 1
    initial: Any = 0.0
    description: str = ""


def _as_port(spec: Port | int | str) -> Port:
    return spec if isinstance(spec, Port) else Port(spec)


def _as_state(spec: State | int | str) -> State:
    return spec if isinstance(spec, State) else State(spec)


class Signals(Mapping):
    """Named vectors (CasADi SX columns) handed to a block method: ``u.w`` or ``u["w"]``."""

    def __init__(self, values: dict[str, Any], what: str):
        self._values = values
        self._what = what

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["_values"][name]
        except KeyError:
            raise AttributeError(f"no {self.__dict__.get('_what', 'signal')} named {name!r}") from None

    def __getitem__(self, name: str) -> Any:
        try:
            return self._values[name]
        except KeyError:
            raise KeyError(f"no {self._what} named {name!r}") from None

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)


@dataclass
class Context:
    """What a block method knows of time: the fixed step ``h`` [s] (a number), the step index
    ``k`` and time ``t = k h`` (symbols), the integration ``method`` and ``substeps``."""

    h: float
    k: Any
    t: Any
    method: str = "rk4"
    substeps: int = 1


def to_column(value: Any, width: int, where: str) -> Any:
    """Convert a block's returned value (number, list, numpy array, SX/DM) to an SX column."""
    if isinstance(value, (ca.SX, ca.MX)):
        v = value
    elif isinstance(value, ca.DM):
        v = ca.SX(value)
    else:
        arr = np.asarray(value, dtype=float)
        v = ca.SX(ca.DM(arr.reshape(-1, 1) if arr.ndim else arr))
    if v.shape[1] != 1 and v.shape[0] == 1:
        v = v.T
    if v.shape[1] != 1:
        v = ca.reshape(v, v.numel(), 1)
    if v.shape[0] == 1 and width > 1:
        v = ca.repmat(v, width, 1)
    if v.shape[0] != width:
        raise BlockError(f"{where} has width {v.shape[0]}, but width {width} is declared")
    return v


class Block:
    """Base class of all blocks. Subclasses declare ``inputs``, ``outputs``, ``params``, ``states``
    and implement ``output`` and either ``update`` (discrete states) or ``derivative``
    (``continuous = True``). ``setup`` may compute port widths or numeric matrices from the
    structural parameters; it runs once per instance, before any equation is built."""

    inputs: ClassVar[dict[str, Port | int | str]] = {}
    outputs: ClassVar[dict[str, Port | int | str]] = {}
    params: ClassVar[dict[str, Param]] = {}
    states: ClassVar[dict[str, State | int | str]] = {}
    continuous: ClassVar[bool] = False

    def __init__(self, name: str = "", **values: Any):
        self.name = name or type(self).__name__
        unknown = set(values) - set(self.params)
        if unknown:
            raise BlockError(f"{type(self).__name__} has no parameter {sorted(unknown)[0]!r}")
        # Numeric values of every parameter (given, else default). setup() may read only the
        # structural ones: the others are symbols in the equations and may change at run time.
        self.p: dict[str, Any] = {}
        for pname, spec in self.params.items():
            v = values.get(pname, spec.default)
            self.p[pname] = v if spec.kind is str else np.asarray(v, dtype=float)
        # Instance copies, which setup() may change.
        self.in_ports: dict[str, Port] = {k: _as_port(v) for k, v in self.inputs.items()}
        self.out_ports: dict[str, Port] = {k: _as_port(v) for k, v in self.outputs.items()}
        self.state_decl: dict[str, State] = {k: _as_state(v) for k, v in self.states.items()}
        self.setup()
        self.in_width = {k: self._width(v.width, f"input {k!r}") for k, v in self.in_ports.items()}
        self.out_width = {k: self._width(v.width, f"output {k!r}") for k, v in self.out_ports.items()}
        self.state_width = {k: self._width(v.width, f"state {k!r}") for k, v in self.state_decl.items()}

    # --- to override -------------------------------------------------------------------------
    def setup(self) -> None:
        """Derive widths and numeric data from structural parameter values in ``self.p``."""

    def output(self, ctx: Context, x: Signals, u: Signals, p: Signals) -> dict[str, Any]:
        raise NotImplementedError(f"{type(self).__name__} defines no output()")

    def update(self, ctx: Context, x: Signals, u: Signals, p: Signals) -> dict[str, Any]:
        """Next discrete state. Only blocks with states and ``continuous = False`` need it."""
        raise NotImplementedError(f"{type(self).__name__} has states but defines no update()")

    def derivative(self, ctx: Context, x: Signals, u: Signals, p: Signals) -> dict[str, Any]:
        """Time derivative of the continuous states (``continuous = True``)."""
        raise NotImplementedError(f"{type(self).__name__} is continuous but defines no derivative()")

    # --- helpers for setup() ------------------------------------------------------------------
    def value(self, name: str) -> Any:
        """The numeric value of a structural parameter (numpy array, or str)."""
        return self.p[name]

    def _width(self, w: int | str, what: str) -> int:
        if isinstance(w, str):
            if w not in self.p:
                raise BlockError(f"{what} width refers to unknown structural parameter {w!r}")
            v = np.asarray(self.p[w], float)
            n = int(v.size) if v.ndim else int(round(float(v)))
        else:
            n = int(w)
        if n < 1:
            raise BlockError(f"{what} would have width {n}; widths must be at least 1")
        return n

    # --- used by the compiler -----------------------------------------------------------------
    def feeds_through(self, out_name: str) -> tuple[str, ...]:
        """The input names that output ``out_name`` depends on at the same step."""
        ft = self.out_ports[out_name].feedthrough
        if ft is True:
            return tuple(self.in_ports)
        if ft is False:
            return ()
        return tuple(ft)

    def initial_state(self, p: Signals) -> dict[str, Any]:
        """Initial state values (numbers, or expressions of the parameters ``p``)."""
        x0 = {}
        for sname, decl in self.state_decl.items():
            init = decl.initial
            x0[sname] = p[init] if isinstance(init, str) else init
        return x0

    def discrete_update(self, ctx: Context, x: Signals, u: Signals, p: Signals) -> dict[str, Any]:
        """x_{k+1}: ``update`` for discrete blocks, an explicit integration of ``derivative`` over
        one step (inputs held) for continuous blocks."""
        if not self.state_decl:
            return {}
        if not self.continuous:
            return self.update(ctx, x, u, p)
        return integrate(self, ctx, x, u, p)


def _stack(d: Mapping[str, Any], widths: dict[str, int], where: str) -> ca.SX:
    return ca.vertcat(*[to_column(d[k], widths[k], f"{where} {k!r}") for k in widths])


def _split(v: ca.SX, widths: dict[str, int]) -> dict[str, ca.SX]:
    out, i = {}, 0
    for k, n in widths.items():
        out[k] = v[i : i + n]
        i += n
    return out


# A derivative of at least this many operations is generated once and called at each stage (below).
STAGE_CALL_MIN_OPERATIONS = 400


def integrate(block: Block, ctx: Context, x: Signals, u: Signals, p: Signals) -> dict[str, Any]:
    """One step h of x' = f(t, x, u) with inputs held, by ``ctx.method`` ('euler' or 'rk4') over
    ``ctx.substeps`` equal sub-steps.

    Where f is evaluated more than once a step and is large (``STAGE_CALL_MIN_OPERATIONS``), it is
    one CasADi function that the stages after the first call (``_stage_function``) instead of a copy
    of its operations per stage: the robot's twelve RK4 stages were 300 KB of straight-line C, more
    than a core's L2 cache beside the Python loop that calls it. The first stage stays inline, where
    it shares its operations with the block's outputs (the same mechanics at the same state). A
    called stage computes the operations of the derivative as written; written out, CasADi's
    simplification on the fly may rewrite some of them given the actual operands (x * (1/tau) ->
    x / tau where a parameter is 1/tau), not exact in floating point: there the two differ in the
    last bits (tests/blocks/test_integrate.py). The FMU and the reference simulation evaluate the
    same model either way, and the shipped robot's steps are the same bit for bit."""
    widths = block.state_width
    n = max(1, int(ctx.substeps))
    dt = ctx.h / n

    def f(t: Any, xv: ca.SX, c_k: Any = ctx.k, uu: Signals = u, pp: Signals = p) -> ca.SX:
        c = Context(ctx.h, c_k, t, ctx.method, ctx.substeps)
        d = block.derivative(c, Signals(_split(xv, widths), "state"), uu, pp)
        missing = set(widths) - set(d)
        if missing:
            raise BlockError(f"{type(block).__name__}.derivative() returned no {sorted(missing)[0]!r}")
        return _stack(d, widths, "derivative of state")

    xv = _stack(dict(x), widths, "state")
    called = (_stage_function(block, f, xv, ctx, u, p) if n > 1 or ctx.method == "rk4" else None) or f
    for i in range(n):
        t = ctx.t + i * dt
        first = f if i == 0 else called  # inline: it shares its operations with the outputs'
        if ctx.method == "euler":
            xv = xv + dt * first(t, xv)
        elif ctx.method == "rk4":
            k1 = first(t, xv)
            k2 = called(t + dt / 2, xv + dt / 2 * k1)
            k3 = called(t + dt / 2, xv + dt / 2 * k2)
            k4 = called(t + dt, xv + dt * k3)
            xv = xv + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        else:
            raise BlockError(f"unknown integration method {ctx.method!r}; use 'euler' or 'rk4'")
    return _split(xv, widths)


def _free_elements(value: Any, symbols: list, actual: list) -> Any:
    """``value`` with each element that is not a constant replaced by a new symbol (appended to
    ``symbols``, the element itself to ``actual``); constants stay, so that they fold as before."""
    if not isinstance(value, ca.SX) or value.is_constant():
        return value
    elements = []
    for i in range(value.nnz()):
        e = value.nz[i]
        if e.is_constant():
            elements.append(e)
        else:
            s = ca.SX.sym(f"e{len(symbols)}")
            symbols.append(s)
            actual.append(e)
            elements.append(s)
    return ca.SX(value.sparsity(), ca.vertcat(*elements)) if elements else value


def _stage_function(block: Block, f, xv: ca.SX, ctx: Context, u: Signals, p: Signals):
    """f(t, xv) as a call of one CasADi function of (t, x, the inputs' and parameters' symbolic
    elements), which CasADi keeps as a call in the expression graph and in the generated C
    (``never_inline``); None where f is small or not a function of those alone."""
    symbols: list = []
    actual: list = []
    k_free = _free_elements(ctx.k, symbols, actual)
    u_free = Signals({n: _free_elements(v, symbols, actual) for n, v in u.items()}, "input")
    p_free = Signals({n: _free_elements(v, symbols, actual) for n, v in p.items()}, "parameter")
    t_sym, x_sym = ca.SX.sym("t"), ca.SX.sym("x", xv.numel())
    env = ca.vertcat(*symbols) if symbols else ca.SX(0, 1)
    try:
        stage = ca.Function(
            f"{type(block).__name__}_stage",
            [t_sym, x_sym, env],
            [f(t_sym, x_sym, k_free, u_free, p_free)],
            {"cse": True},
        )
    except Exception as e:  # e.g. free symbols that are not the step's, inputs' or parameters'
        _log.debug("%s: its stages written out (%s)", block.name, e)
        return None  # the stages written out (which raise again whatever is the block's own error)
    if stage.n_instructions() < STAGE_CALL_MIN_OPERATIONS:
        return None
    env_actual = ca.vertcat(*actual) if actual else ca.SX(0, 1)
    return lambda t, xs: stage.call([t, xs, env_actual], False, True)[0]


def check_value(name: str, spec: Param, value: Any) -> str | None:
    """Check a parameter value against its declaration (shape, finiteness, integrality, bounds:
    zerog_fmu.core.values). Returns a message naming what is wrong, or None."""
    if spec.kind is str:
        return None if isinstance(value, str) else f"parameter {name!r} must be a string, got {value!r}"
    shape = spec.expected_shape()
    lo, hi = spec.bounds
    rule = Rule(shape=shape if isinstance(shape, tuple) else None, integer=spec.integer, min=lo, max=hi)
    return problem(name, value, rule, noun="parameter") or None
