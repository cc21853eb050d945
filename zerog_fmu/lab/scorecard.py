"""The figures of merit of an emulation run (seed ch. 2 and issue 9), their definitions, the seed's
values and the goals, and the table printed beside them.

``compute_metrics(signals, craft, ideal, bounds)`` takes the recorded signals (``SIGNALS``, one row
per step t_k = k h), the emulated spacecraft, the ideal spacecraft's motion under the same wrench
(``zerog_fmu.lab.ideal``) and the estimates' projection bounds (``zerog_fmu.lab.estimates``).
Every figure is defined in ``DEFINITIONS`` (written into metrics.json); the generic measures are
in ``zerog_fmu.lab.metrics``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from zerog_fmu.lab import metrics as mt
from zerog_fmu.lab.ideal import Spacecraft
from zerog_fmu.lab.testbed import TITAN_Q_MAX, TITAN_Q_MIN

JOINT_NAMES = ("Azimuth", "Shoulder", "Elbow", "Pitch", "Yaw", "Wrist")
SLOW_CORNER = 2.0  # Hz, for emulation_error_slow
WINDOW = 60.0  # s: the figures also measured over the run's last minute
DEAD_BAND = 0.02  # valve command (of the +-1 range) a reversal must cross
AT_BOUND = 1e-6  # of the box width: an estimate this close to a bound is held by it

# What a run records besides "t" [s]: name -> (width, meaning). The estimate signals (found in the
# diagram, ``zerog_fmu.lab.estimates``) come on top.
SIGNALS: dict[str, tuple[int, str]] = {
    "fe": (6, "external wrench on the prototype [N, N m], world"),
    "fe_est": (6, "the Master's sensed external wrench gp + A^T (fs - f0)"),
    "qd": (6, "desired joint rates [rad/s]"),
    "w": (6, "measured joint rates, as the rate sensors read them [rad/s]"),
    "w_f": (6, "the joint rates the controllers use (the Master's filtered measurement) [rad/s]"),
    "w_true": (6, "true joint rates [rad/s]"),
    "q_true": (6, "true joint angles [rad]"),
    "tauId": (6, "desired actuator torques [N m]"),
    "tauI": (6, "actuator torques [N m]"),
    "u": (6, "valve commands"),
    "v_desired": (6, "the trajectory generator's twist [m/s, rad/s]"),
    "v_true": (6, "true twist of the prototype's centre of mass [m/s, rad/s], world"),
    "p_true": (3, "true position of the prototype's centre of mass [m], world"),
    "attitude": (9, "true prototype attitude, row-major"),
    "pushed": (6, "the Master's push detection per wrench component (1: integrated by the generator)"),
    "guard_mode": (1, "the workspace guard: 0 emulating, 1 stopping, 2 holding"),
}

# The seed's reported figures (ch. 2 and 1.4) and the goals (issue 9), as fractions.
SEED: dict[str, Any] = {
    "impulsive": {"velocity_tracking_error": 0.15, "torque_tracking_error": 0.018},
    "smooth": {"velocity_tracking_error": 0.14, "torque_tracking_error": 0.02},
    "identification_error": 0.0111,
}
GOALS: dict[str, float] = {
    "emulation_error_linear": 0.05,
    "emulation_error_angular": 0.05,
    "attitude_error_end_deg": 2.0,
    "position_error_end_m": 0.02,
    "velocity_tracking_error": 0.10,
    "torque_tracking_error": 0.018,
    "estimates_at_bound": 0.01,
    "valve_reversals_per_s": 1.0,
    "identification_error": 0.0111,
}

RATIO = (
    "sqrt(sum_k |d_k - a_k|^2) / sqrt(sum_k |d_k|^2) over every sample and element: the seed's "
    "|qd - q'| / |qd| as a ratio of norms (RMS error over RMS desired)"
)
DEFINITIONS: dict[str, str] = {
    "emulation_error_linear": (
        "the prototype's centre-of-mass velocity against the ideal spacecraft's (1.1, same wrench, from rest, "
        f"same start), world [m/s]: {RATIO}, d the ideal's, a the prototype's"
    ),
    "emulation_error_angular": "the same for the angular velocities [rad/s]",
    "emulation_error": (
        "sqrt(sum_k e_k^T M_k e_k) / sqrt(sum_k v_k^T M_k v_k), e = v_true - v_ideal, M_k = diag(ms I, R_k Is R_k^T): "
        "the twist error in kinetic-energy weight (linear and angular together; dominated by the linear part)"
    ),
    "emulation_error_slow": "emulation_error with both twists low-passed below 2 Hz (zero phase): drift and lag only",
    "attitude_error_end_deg": "angle of R_true R_ideal^T at the end of the run [deg]",
    "attitude_error_max_deg": "its largest value during the run [deg]",
    "position_error_end_m": "|p_true - p_ideal| of the centre of mass at the end of the run [m]",
    "position_error_max_m": "its largest value during the run [m]",
    "position_error_floor_m": (
        "the RMS position error at the end that the JR3's white noise alone (the plant's jr3_noise, moved to "
        "the Master's centre of mass with the force's lever) leaves, integrated by the generator on the "
        "components the Master counts as pushed: the square root of the sum over those samples of "
        "(h (T - t_k))^2 times the noise's variance in world axes, divided by the spacecraft's mass "
        "(zerog_fmu.lab.metrics.noise_drift_floor; the generator integrating with the spacecraft's mass, as "
        "with mode_measured_reaction 1); what no emulator that integrates the sensed pushes can beat with this "
        "sensor and these pushes. Null without JR3 noise, and when the workspace guard stopped the emulation "
        "(the held prototype no longer drifts)"
    ),
    "attitude_error_floor_deg": "the same for the attitude, through the spacecraft's inertia [deg]",
    "generator_error": "emulation_error of the trajectory generator's twist (1.3) instead of the prototype's",
    "twist_tracking_error": "emulation_error of the prototype's twist against the generator's",
    "velocity_tracking_error": f"qd against w_f, the measured rates as the controllers use them (filtered): {RATIO}",
    "velocity_tracking_error_measured": "the same against the rate sensors' readings w (noise, Elbow jumps)",
    "velocity_tracking_error_true": "the same against the true joint rates (not measurable in the lab)",
    "velocity_tracking_error_pointwise": (
        "mean of |qd_k - w_f_k| / |qd_k| over the samples where |qd_k| > 10 % of its largest value"
    ),
    "torque_tracking_error": (
        f"tauId against tauI: {RATIO} (tauId includes the holding torques, as the seed's uncalibrated "
        "pressure torques do)"
    ),
    "torque_tracking_error_dynamic": (
        "the same after removing the holding torques tauI_0 from both: the error relative to what moves"
    ),
    "estimates_at_bound": (
        "the largest, over every adaptive estimate, fraction of the samples at which it is within 1e-6 of its "
        "box width of a projection bound (theta_min / theta_max of its block); per estimate under 'estimates'"
    ),
    "valve_reversals_per_s": (
        f"the largest, over the joints, number of valve reversals per second: sign changes of u across a dead "
        f"band of +-{DEAD_BAND:g} (s_k = +1 for u_k > {DEAD_BAND:g}, -1 for u_k < -{DEAD_BAND:g}, else the last "
        "such sign; a reversal is a change of s between +1 and -1); chattering is more than the goal"
    ),
    "joint_limit_margin_deg": (
        "the smallest distance of a true joint angle to its limit during the run [deg]; negative: past the limit"
    ),
    "last_60_s": "the tracking, emulation and valve figures over the run's last 60 s (the whole run if shorter)",
    "per_joint": "the velocity, torque and valve figures of each joint on its own",
    "estimates": "per estimate signal: its bounds and the fraction of the run each element spent at one",
    "identification_error": (
        "||W - W_est||_F / ||W||_F over the calibration's static poses (seed 1.4's definition, N and N m "
        "stacked), with the seed's residuals in the readings (zerog_fmu.lab.static_poses); the Master itself "
        "gets the same calibration from readings with only the residuals the simulated plant has too "
        "(identification.master)"
    ),
    "identification_prediction_error": (
        "the same at 200 other poses against their settled readings: what the gravity compensation meets at rest"
    ),
    "null_values": "a relative figure whose reference is at rest throughout its window (RMS below 1e-9 m/s, rad/s) is undefined and written as null",
}


def check_signals(signals: Mapping[str, np.ndarray], estimates: Mapping[str, Any] | None = None) -> int:
    """The number of samples; raises ValueError naming a missing or misshapen signal."""
    n = len(signals["t"])
    widths = {name: w for name, (w, _) in SIGNALS.items()}
    widths.update({name: len(lo) for name, (lo, _) in dict(estimates or {}).items()})
    for name, width in widths.items():
        if name not in signals:
            raise ValueError(f"the run recorded no signal {name!r}")
        if np.shape(signals[name]) != (n, width):
            raise ValueError(f"signal {name!r} has shape {np.shape(signals[name])}, expected ({n}, {width})")
    return n


def _tracking(
    s: Mapping[str, np.ndarray], v_ideal: np.ndarray, M: np.ndarray, duration: float, hold: np.ndarray
) -> dict[str, Any]:
    """The figures measured over any stretch of samples (the whole run, its last minute); ``hold``
    the holding torques (tauI at the start of the run)."""
    qd, tau_d, tau = s["qd"], s["tauId"], s["tauI"]
    return {
        "velocity_tracking_error": mt.relative_error(s["w_f"], qd),
        "velocity_tracking_error_measured": mt.relative_error(s["w"], qd),
        "velocity_tracking_error_true": mt.relative_error(s["w_true"], qd),
        "torque_tracking_error": mt.relative_error(tau, tau_d),
        "torque_tracking_error_dynamic": mt.relative_error(tau - hold, tau_d - hold),
        "emulation_error_linear": mt.relative_error(s["v_true"][:, :3], v_ideal[:, :3]),
        "emulation_error_angular": mt.relative_error(s["v_true"][:, 3:], v_ideal[:, 3:]),
        "emulation_error": mt.kinetic_error(s["v_true"], v_ideal, M),
        "valve_reversals_per_s": max(mt.reversals_per_second(s["u"], duration, DEAD_BAND)),
    }


def compute_metrics(
    signals: Mapping[str, np.ndarray],
    craft: Spacecraft,
    ideal: Mapping[str, np.ndarray],
    bounds: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
    wrench_noise: np.ndarray | None = None,
) -> dict[str, Any]:
    """The figures of merit (``DEFINITIONS``) of one run; ``wrench_noise``, the JR3 noise's
    covariance at the centre of mass in sensor axes (``metrics.wrench_noise_covariance``), for the
    drift floors (null without it, or when the workspace guard stopped the run)."""
    bounds = dict(bounds or {})
    n = check_signals(signals, bounds)
    # contiguous copies: sums then run in one order whichever backend recorded the signals
    s = {k: np.ascontiguousarray(v, float) for k, v in signals.items()}
    t = s["t"]
    step = float(t[1] - t[0]) if n > 1 else 1.0
    duration = n * step
    M = mt.spacecraft_metric(craft.mass, craft.inertia, ideal["R"])
    v_ideal = np.asarray(ideal["v"], float)
    hold = s["tauI"][:1]
    out: dict[str, Any] = _tracking(s, v_ideal, M, duration, hold)
    attitude = np.degrees(mt.rotation_angle(s["attitude"], ideal["R"]))
    position = np.linalg.norm(s["p_true"] - ideal["p"], axis=1)
    margin = np.degrees(np.minimum(s["q_true"] - TITAN_Q_MIN, TITAN_Q_MAX - s["q_true"]))
    out.update(
        emulation_error_slow=mt.kinetic_error(
            mt.smoothed(s["v_true"], step, SLOW_CORNER), mt.smoothed(v_ideal, step, SLOW_CORNER), M
        ),
        attitude_error_end_deg=float(attitude[-1]),
        attitude_error_max_deg=float(attitude.max()),
        position_error_end_m=float(position[-1]),
        position_error_max_m=float(position.max()),
        generator_error=mt.kinetic_error(s["v_desired"], v_ideal, M),
        twist_tracking_error=mt.kinetic_error(s["v_true"], s["v_desired"], M),
        velocity_tracking_error_pointwise=mt.mean_pointwise_error(s["w_f"], s["qd"], 0.1),
        joint_limit_margin_deg=float(margin.min()),
    )
    floor: tuple[float | None, float | None] = (None, None)
    if wrench_noise is not None and np.any(wrench_noise) and not np.any(s["guard_mode"] > 0.5):
        floor = mt.noise_drift_floor(
            s["pushed"], s["attitude"], wrench_noise, step, craft.mass, craft.inertia
        )
    out.update(position_error_floor_m=floor[0], attitude_error_floor_deg=floor[1])
    estimates = {}
    for name, (lo, hi) in bounds.items():
        fractions = mt.fraction_at_bounds(s[name], lo, hi, AT_BOUND)
        estimates[name] = {"fraction_at_bound": fractions, "min": lo.tolist(), "max": hi.tolist()}
    out["estimates_at_bound"] = max((max(e["fraction_at_bound"]) for e in estimates.values()), default=0.0)
    out["estimates"] = estimates
    last = slice(int(np.searchsorted(t, t[-1] - WINDOW + step / 2)), None)  # the samples of the last minute
    window = {k: v[last] for k, v in s.items()}
    out["last_60_s"] = _tracking(window, v_ideal[last], M[last], len(t[last]) * step, hold)
    reversals = mt.reversals_per_second(s["u"], duration, DEAD_BAND)
    columns = {
        "velocity_tracking_error": mt.per_column_error(s["w_f"], s["qd"]),
        "velocity_tracking_error_true": mt.per_column_error(s["w_true"], s["qd"]),
        "torque_tracking_error": mt.per_column_error(s["tauI"], s["tauId"]),
        "torque_tracking_error_dynamic": mt.per_column_error(s["tauI"] - hold, s["tauId"] - hold),
        "valve_reversals_per_s": reversals,
        "joint_limit_margin_deg": margin.min(axis=0).tolist(),
    }
    out["per_joint"] = {
        name.lower(): {key: values[i] for key, values in columns.items()}
        for i, name in enumerate(JOINT_NAMES)
    }
    return out


# --- the table ----------------------------------------------------------------------------------

TABLE_ROWS = (
    ("emulation, linear", "emulation_error_linear", "%"),
    ("emulation, angular", "emulation_error_angular", "%"),
    ("emulation, kinetic", "emulation_error", "%"),
    ("attitude at the end", "attitude_error_end_deg", "deg"),
    ("position at the end", "position_error_end_m", "m"),
    ("attitude, JR3 floor", "attitude_error_floor_deg", "deg"),
    ("position, JR3 floor", "position_error_floor_m", "m"),
    ("velocity, measured", "velocity_tracking_error", "%"),
    ("velocity, true", "velocity_tracking_error_true", "%"),
    ("torque, total", "torque_tracking_error", "%"),
    ("torque, dynamic", "torque_tracking_error_dynamic", "%"),
    ("torque, last 60 s", "last_60_s.torque_tracking_error", "%"),
    ("estimates at bound", "estimates_at_bound", "%"),
    ("valve reversals", "valve_reversals_per_s", "1/s"),
    ("identification", "identification_error", "%"),
)


def lookup(result: Mapping[str, Any], key: str) -> Any:
    """``result[key]``, a dotted key reaching into nested dicts (``last_60_s.torque_tracking_error``)."""
    value: Any = result
    for part in key.split("."):
        if not isinstance(value, Mapping) or part not in value:
            return None
        value = value[part]
    return value


def _fmt(value: Any, unit: str) -> str:
    if value is None or not np.isfinite(value):
        return "-"
    if unit == "%":
        return f"{100 * value:.3g} %"
    return f"{value:.3g} {unit}"


def table(results: list[Mapping[str, Any]]) -> str:
    """The measured figures of one or more runs beside the seed's and the goals."""
    head = f"{'metric':<22}{'scenario':<11}{'measured':>12}{'seed':>10}{'goal':>13}  met"
    lines = [head, "-" * len(head)]
    for label, key, unit in TABLE_ROWS:
        base = key.split(".")[-1]
        for r in results:
            value = lookup(r, key)
            seed = lookup(r, f"seed.{base}")
            goal = GOALS.get(base)
            met = (
                "-"
                if value is None or goal is None
                else ("yes" if value <= goal else f"no (x{value / goal:.1f})")
            )
            goal_text = "-" if goal is None else "<= " + _fmt(goal, unit)
            lines.append(
                f"{label:<22}{r['scenario']:<11}{_fmt(value, unit):>12}{_fmt(seed, unit):>10}{goal_text:>13}  {met}"
            )
    return "\n".join(lines)
