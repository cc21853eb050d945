"""When is the prototype being pushed? Push detection and re-zeroing of the force sensor, so that
calibration residuals and sensor noise stay out of the emulated spacecraft (1.3).

The trajectory generator integrates the sensed wrench fe_est = gp + A^T (fs - f0) (1.4). Whatever
is left in it when nobody pushes (the JR3 offsets' residual after identification, ~2e-4 N m; a
centre-of-mass error of micrometres, whose gravity moment follows the attitude; the JR3 noise,
whose integral is a random walk of the spacecraft's velocity) the generator integrates faithfully
into a spurious drift: 18 deg of attitude error in 60 s before this block. ``PushDetector`` tells
from the data alone, per component of the wrench (world axes at the centre of mass), whether an
external push acts:

- r = fe_est - b, the wrench with the bias estimate b removed, is low-passed (time constant
  ``tau_detect``) to s; a component is pushed once |s_i| has been above ``threshold_i`` for
  ``confirm`` seconds (0 by default: 30 ms rejects the prototype's own jolts, when a joint
  reverses, but the emulated push then starts later: measured worse), and stays so after
  |s_i| fell below its threshold until r_i, low-passed with a time constant of its own
  ``tau_tail`` (to z_i; by default 0.05 s, as ``tau_detect``), changes sign (the push's tail is
  over and the noise has taken over), or at most ``hold`` seconds: the tail of a push, below the
  threshold, is still integrated, and no more than that (the JR3's noise integrated while a
  component counts as pushed becomes a lasting velocity error of the emulated spacecraft). The
  tail of a smooth push decays below the prototype's vibration in fe_est (+-0.3 N m) long before
  it is over: judged on s (50 ms), the smooth run's first moment about z ended 0.1 s after its
  threshold, and the rest of its impulse (8 mN m s: 0.16 deg/s of the spacecraft's spin) was
  lost. A longer ``tau_tail`` keeps such tails, but also integrates what follows a short pulse
  (the prototype catching up): 0.5 s measured over 80 s, smooth: linear momentum error 292 -> 96
  mN s; impulsive: 53 -> 165 mN s. The default is the detector's own filter's time constant;
- while a component is not pushed, b_i follows r_i slowly (time constant ``tau_bias``): the
  re-zeroing, on the prototype at rest or drifting freely (its inertial reaction averages to
  zero), and the generator takes the component as zero (1.1 with fe_i = 0); what the re-zeroing
  took of a push before its detection is given back at the onset (J_i / tau_bias, below);
- the impulse of a push before its detection is not lost: while quiet, the block integrates r_i
  into J_i since s_i last changed sign (a push keeps its sign from its start to its detection;
  at rest the noise makes s_i cross zero every few tens of milliseconds, so J_i holds little
  else), and hands J_i over from the first pushed step on, spread with the time constant
  ``tau_release`` (a velocity step the robot could not follow would jolt the prototype): a slow
  push's whole rise to its threshold comes with it.

Outputs: ``wrench`` (r on the pushed components, 0 on the others, plus the handed-over impulse:
for the trajectory generator), ``push`` (the same without the hand-over: for a feed-forward of
the push, which a one-step impulse would only kick),
``pushed`` (1 / 0 per component), ``bias`` (the estimate b of the remaining offset, world axes at
the centre of mass, the same frame as fe_est) and ``quiet_time`` (seconds since the last push on
any component). A push weaker than the threshold and slower than ``tau_bias`` is taken for
bias: the thresholds are the smallest push the emulation sees, set above the noise and the
prototype's vibration in fe_est (about 5 of their deviations after the low-pass).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from zerog_fmu.blocks.core import Block, Context, Param, Port, Signals, State
from zerog_fmu.blocks.math import as_casadi


class PushDetector(Block):
    """Push detection per wrench component and re-zeroing of the sensed wrench when nothing
    pushes (module docstring). Outputs ``wrench`` and ``pushed`` are fed through from ``fe_est``;
    ``bias`` and ``quiet_time`` come from the state."""

    inputs = {"fe_est": Port(6, unit="N, N m", description="gp + A^T (fs - f0) at the centre of mass, world")}
    outputs = {
        "wrench": Port(6, feedthrough=True, unit="N, N m", description="the external wrench for (1.3)"),
        "push": Port(
            6,
            feedthrough=True,
            unit="N, N m",
            description="the wrench on the pushed components, no hand-over",
        ),
        "pushed": Port(6, feedthrough=True, unit="1", description="1 where a push acts on the component"),
        "bias": Port(6, unit="N, N m", description="estimate of the remaining offset in fe_est"),
        "quiet_time": Port(1, unit="s", description="time since the last push on any component"),
    }
    params = {
        "threshold": Param(
            np.array([3.0, 3.0, 3.0, 0.2, 0.2, 0.2]),
            unit="N, N m",
            bounds=(0, None),
            shape=(6,),
            tunable=True,
            description="smallest push detected, per component (after the low-pass)",
        ),
        "tau_detect": Param(
            0.05, unit="s", bounds=(1e-6, None), tunable=True, description="low-pass of the detector"
        ),
        "tau_tail": Param(
            np.full(6, 0.05),
            unit="s",
            bounds=(1e-6, None),
            shape=(6,),
            tunable=True,
            description="low-pass whose change of sign ends a push's tail (0.05 s by default, as tau_detect)",
        ),
        "tau_release": Param(
            0.02,
            unit="s",
            bounds=(0, None),
            tunable=True,
            description="the pending impulse is handed over with this time constant (0: in one step)",
        ),
        "confirm": Param(
            0.0,
            unit="s",
            bounds=(0, None),
            tunable=True,
            description="a push is detected once above its threshold this long (jolts are shorter)",
        ),
        "hold": Param(
            2.0,
            unit="s",
            bounds=(0, None),
            tunable=True,
            description="longest tail of a push below the threshold",
        ),
        "tau_bias": Param(
            5.0, unit="s", bounds=(1e-3, None), tunable=True, description="time constant of the re-zeroing"
        ),
        "bias0": Param(np.zeros(6), unit="N, N m", shape=(6,), description="initial bias estimate"),
        "enable": Param(
            1.0,
            bounds=(0, 1),
            tunable=True,
            unit="1",
            description="1: detect and re-zero; 0: pass fe_est through as pushed everywhere (the seed)",
        ),
    }
    states = {
        "s": State(6, description="low-passed r"),
        "z": State(6, description="r low-passed with tau_tail"),
        "b": State(6, initial="bias0", description="bias estimate"),
        "quiet": State(6, description="seconds each component has been below its threshold"),
        "above": State(6, description="seconds each component has been above its threshold"),
        "pushed": State(6, description="the previous step's pushed flags"),
        "J": State(6, description="integral of r since s last changed sign, while quiet"),
        "W": State(6, description="the part of the pending impulse still to hand over"),
        "since": State(1, 1e9, description="seconds since the last push on any component"),
    }

    def step(self, ctx: Context, x: Signals, u: Signals, p: Signals) -> tuple[dict[str, Any], dict[str, Any]]:
        """(outputs of this step, next state)."""
        on = p.enable > 0.5
        ones, zeros = ca.DM.ones(6, 1), ca.DM.zeros(6, 1)
        r = u.fe_est - x.b
        s = x.s + (1 - ca.exp(-ctx.h / p.tau_detect)) * (r - x.s)
        z = x.z + (1 - ca.exp(-ctx.h / as_casadi(p.tau_tail))) * (r - x.z)
        above = ca.fabs(s) > as_casadi(p.threshold)
        lasting = ca.if_else(above, x.above + ctx.h, zeros)  # how long it has been above
        confirmed = ca.logic_and(above, lasting >= p.confirm - 1e-9)
        was = x.pushed > 0.5
        tail = ca.logic_and(ca.logic_and(was, x.quiet < p.hold), z * x.z > 0)
        pushed = ca.logic_or(ca.logic_or(confirmed, tail), ca.logic_not(on))
        flags = ca.if_else(pushed, ones, zeros)
        onset = ca.logic_and(pushed, ca.logic_not(was))
        owed = ca.if_else(onset, x.J, ca.if_else(pushed, x.W, zeros))
        keep = ca.exp(-ctx.h / ca.fmax(p.tau_release, 1e-9))  # 0: all in one step
        wrench = ca.if_else(pushed, r + owed * (1 - keep) / ctx.h, zeros)
        # the pending impulse: the integral of r since s last changed sign (a push keeps its sign
        # from its start to its detection; at rest the noise makes s cross zero every few tens of ms)
        pending = ca.if_else(s * x.s > 0, x.J + ctx.h * r, ctx.h * r)
        settled = ca.logic_and(on, ca.logic_not(pushed))
        nxt = {
            "s": s,
            "z": z,
            # re-zeroing while quiet; at an onset, the part of the push it took for bias (over the
            # pending window: J / tau_bias) is given back
            "b": x.b
            + ca.if_else(settled, (ctx.h / p.tau_bias) * r, ca.if_else(onset, -x.J / p.tau_bias, zeros)),
            "quiet": ca.if_else(above, zeros, x.quiet + ctx.h),
            "above": lasting,
            "pushed": flags,
            "J": ca.if_else(pushed, zeros, pending),
            "W": owed * keep,
            "since": ca.if_else(ca.mmax(flags) > 0.5, 0, x.since + ctx.h),
        }
        push = ca.if_else(pushed, r, zeros)
        return {"wrench": wrench, "push": push, "pushed": flags, "bias": x.b, "quiet_time": x.since}, nxt

    def output(self, ctx: Context, x: Signals, u: Signals, p: Signals) -> dict[str, Any]:
        return self.step(ctx, x, u, p)[0]

    def update(self, ctx: Context, x: Signals, u: Signals, p: Signals) -> dict[str, Any]:
        return self.step(ctx, x, u, p)[1]
