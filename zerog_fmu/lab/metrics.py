"""Figures of merit of an emulation run (seed ch. 2), on sampled signals.

All signals are arrays with one row per sample t_k = k h (k = 0..N) and one column per element.

- ``relative_error(actual, desired)`` = sqrt(sum_k |d_k - a_k|^2) / sqrt(sum_k |d_k|^2): the seed's
  e = |qd - q'| / |qd| taken as a ratio of norms over the whole run (every sample, every column),
  i.e. the RMS error over the RMS of the desired signal. The seed calls its figure the "average
  relative error" without saying how it averages; this form does not blow up where qd crosses
  zero, and equals the seed's pointwise ratio when the error is proportional to qd.
- ``mean_pointwise_error(actual, desired, threshold)`` = the mean over the samples with
  |d_k| > threshold max_k |d_k| of |d_k - a_k| / |d_k|: the seed's ratio sample by sample,
  averaged in time where the desired signal is not negligible (reported beside the first).
- ``kinetic_error(v, v_ideal, M)`` = sqrt(sum_k e_k^T M_k e_k) / sqrt(sum_k v_k^T M_k v_k),
  e = v - v_ideal: the relative error of a twist [v; w] (m/s and rad/s) weighted by the inertia
  M_k = diag(m I, I_k) of the ideal body, so that linear and angular velocity add up consistently
  (in kinetic energy); the emulation error.
- A reference at rest (its RMS below ``AT_REST`` = 1e-9, in m/s and rad/s: a free body after its
  pushes carries ~1e-13 of rounding) has no relative error: those figures are nan (null in
  metrics.json), as for a reference that is exactly zero.
- ``smoothed(x, step, corner)``: x through a zero-phase second-order Butterworth low-pass of corner
  ``corner`` Hz (forward and backward), to split an error into its slow part (drift, lag) and its
  fast part (vibration).
- ``rotation_angle(R, R_ref)``: the angle of R R_ref^T per sample (the attitude error), from
  atan2(|R - R^T|_F / (2 sqrt 2), (tr R - 1) / 2), accurate near 0 and near pi.
- ``reversals_per_second(u, duration, dead_band)``: per column, how often the signal changes sign
  across a dead band: s_k = +1 where u_k > dead_band, -1 where u_k < -dead_band, else the last
  such sign; a reversal is a change of s between +1 and -1 (valve chattering).
- ``noise_drift_floor(pushed, attitude, covariance, step, mass, inertia_body)``: the RMS position
  and attitude error at the end of a run that a white noise of the sensed wrench alone leaves in
  an emulated spacecraft whose generator integrates component i of the wrench (world axes, at
  the centre of mass) while ``pushed[:, i]``: a noise sample n_k at t_k is an impulse h n_k, a
  velocity error M_k^-1 h n_k that drifts until the end T (torque-free, small angles, the inertia
  of that sample), so the error at the end has the covariance
  sum_k (h (T - t_k))^2 M_k^-1 S_k B_k Sigma B_k^T S_k M_k^-T, with S_k the pushed components,
  B_k = diag(R_k, R_k) the sensor axes in world axes and Sigma the noise's covariance in sensor
  axes; the figures are the square roots of its traces (linear [m], angular [deg]).
- ``fraction_at_bounds(x, lower, upper, tolerance)``: per column, the fraction of samples within
  ``tolerance`` (a fraction of upper - lower) of either bound (an adaptive estimate held by its
  projection).
"""

from __future__ import annotations

from typing import Any

import numpy as np

AT_REST = 1e-9  # RMS of a reference below which a relative error is undefined (SI units)


def _at_rest(d: np.ndarray) -> bool:
    return not d.size or float(np.sqrt(np.einsum("ij,ij->", d, d) / len(d))) < AT_REST


def _rows(x: Any) -> np.ndarray:
    a = np.asarray(x, float)
    return a.reshape(len(a), -1)


def _check(actual: np.ndarray, desired: np.ndarray) -> None:
    if actual.shape != desired.shape:
        raise ValueError(f"signals of different shapes: {actual.shape} and {desired.shape}")


def _norm(x: np.ndarray) -> float:
    """The Frobenius norm, without BLAS (whose threads spin on a busy machine)."""
    return float(np.sqrt(np.einsum("ij,ij->", x, x)))


def relative_error(actual: Any, desired: Any) -> float:
    """sqrt(sum |desired - actual|^2) / sqrt(sum |desired|^2) over every sample and column;
    nan when the desired signal is at rest throughout (``AT_REST``)."""
    a, d = _rows(actual), _rows(desired)
    _check(a, d)
    return float("nan") if _at_rest(d) else _norm(d - a) / _norm(d)


def per_column_error(actual: Any, desired: Any) -> list[float]:
    """``relative_error`` of each column on its own."""
    a, d = _rows(actual), _rows(desired)
    _check(a, d)
    return [relative_error(a[:, j], d[:, j]) for j in range(a.shape[1])]


def mean_pointwise_error(actual: Any, desired: Any, threshold: float = 0.1) -> float:
    """Mean over samples with |d_k| > threshold max |d| of |d_k - a_k| / |d_k| (row norms)."""
    a, d = _rows(actual), _rows(desired)
    _check(a, d)
    size = np.linalg.norm(d, axis=1)
    keep = size > threshold * size.max() if size.size and size.max() > 0 else np.zeros(len(d), bool)
    if not keep.any():
        return float("nan")
    return float(np.mean(np.linalg.norm(d[keep] - a[keep], axis=1) / size[keep]))


def spacecraft_metric(mass: float, inertia_body: Any, attitude: Any) -> np.ndarray:
    """M_k = diag(m I, R_k I_b R_k^T) (N, 6, 6) for the attitudes R_k (N, 9 row-major or N, 3, 3)."""
    R = np.asarray(attitude, float).reshape(-1, 3, 3)
    M = np.zeros((len(R), 6, 6))
    M[:, :3, :3] = mass * np.eye(3)
    M[:, 3:, 3:] = R @ np.asarray(inertia_body, float) @ R.transpose(0, 2, 1)
    return M


def kinetic_error(v: Any, v_ideal: Any, M: np.ndarray) -> float:
    """sqrt(sum_k e_k^T M_k e_k) / sqrt(sum_k v_ideal_k^T M_k v_ideal_k), e = v - v_ideal;
    nan when the ideal body is at rest throughout (``AT_REST``)."""
    a, d = _rows(v), _rows(v_ideal)
    _check(a, d)
    if _at_rest(d):
        return float("nan")
    e = a - d
    num = float(np.einsum("ki,kij,kj->", e, M, e))
    den = float(np.einsum("ki,kij,kj->", d, M, d))
    return float(np.sqrt(num / den)) if den > 0 else float("nan")


def smoothed(x: Any, step: float, corner: float) -> np.ndarray:
    """Zero-phase second-order Butterworth low-pass (corner [Hz]) of each column, forward and back."""
    from scipy.signal import butter, sosfiltfilt

    a = _rows(x)
    sos = butter(2, corner, fs=1.0 / step, output="sos")
    return sosfiltfilt(sos, a, axis=0) if len(a) > 12 else a.copy()


def rotation_angle(R: Any, R_ref: Any) -> np.ndarray:
    """Angle [rad] of R_k R_ref_k^T for each sample (attitudes (N, 9) row-major or (N, 3, 3))."""
    A = np.asarray(R, float).reshape(-1, 3, 3) @ np.asarray(R_ref, float).reshape(-1, 3, 3).transpose(0, 2, 1)
    sin = np.linalg.norm(A - A.transpose(0, 2, 1), axis=(1, 2)) / (2 * np.sqrt(2))
    cos = (np.trace(A, axis1=1, axis2=2) - 1) / 2
    return np.arctan2(sin, cos)


def reversals_per_second(u: Any, duration: float, dead_band: float) -> list[float]:
    """Sign changes of each column across the dead band, per second of ``duration``."""
    a = _rows(u)
    out = []
    for col in a.T:
        s = np.sign(col) * (np.abs(col) > dead_band)
        outside = s[s != 0]
        out.append(float(np.count_nonzero(outside[1:] != outside[:-1])) / duration if duration > 0 else 0.0)
    return out


def fraction_at_bounds(x: Any, lower: Any, upper: Any, tolerance: float = 1e-6) -> list[float]:
    """Per column, the fraction of samples with x <= lower + tol or x >= upper - tol,
    tol = tolerance (upper - lower); an infinite bound is never reached."""
    a = _rows(x)
    lo, hi = (
        np.broadcast_to(np.asarray(lower, float), a.shape[1:]),
        np.broadcast_to(np.asarray(upper, float), a.shape[1:]),
    )
    width = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
    at = (a <= lo + tolerance * width) | (a >= hi - tolerance * width)
    return [float(v) for v in at.mean(axis=0)] if len(a) else [0.0] * a.shape[1]


def wrench_noise_covariance(sigma: Any, lever: Any) -> np.ndarray:
    """Covariance (6, 6) in sensor axes of a force/torque sensor's white noise (independent
    deviations ``sigma`` = [force; moment] at the sensor) moved to a point ``lever`` from the
    sensor (the centre of mass): the moment there is n_m - lever x n_f."""
    sig = np.asarray(sigma, float).reshape(6)
    c = np.asarray(lever, float).reshape(3)
    C = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    T = np.block([[np.eye(3), np.zeros((3, 3))], [-C, np.eye(3)]])
    return T @ np.diag(sig**2) @ T.T


def noise_drift_floor(
    pushed: Any, attitude: Any, covariance: Any, step: float, mass: float, inertia_body: Any
) -> tuple[float, float]:
    """(position [m], attitude [deg]): the RMS errors at the end that the sensed wrench's white
    noise of ``covariance`` (6 x 6, sensor axes, at the centre of mass) leaves while integrated on
    the pushed components (module docstring); ``attitude``: R_k row-major (N, 9), the sensor's
    (the body's) axes in world axes. Only the force and moment blocks of the covariance enter:
    each component drifts on its own (to within a step: the impulse of sample k counts from
    t_k)."""
    S = np.asarray(pushed, float) > 0.5
    n = len(S)
    k = np.flatnonzero(S.any(axis=1))  # only the samples at which something is integrated
    if len(k) == 0:
        return 0.0, 0.0
    S = S[k]
    R = np.asarray(attitude, float).reshape(-1, 3, 3)[k]
    Rt = R.transpose(0, 2, 1)
    cov = np.asarray(covariance, float)
    weight = (step * (n - 1 - k) * step) ** 2  # (h (T - t_k))^2
    force = (R @ cov[:3, :3] @ Rt) * (S[:, :3, None] & S[:, None, :3])
    moment = (R @ cov[3:, 3:] @ Rt) * (S[:, 3:, None] & S[:, None, 3:])
    linear = np.einsum("k,kii->", weight, force) / mass**2
    inverse = R @ np.linalg.inv(np.asarray(inertia_body, float)) @ Rt  # world axes
    angular = np.einsum("k,kij,kjl,kil->", weight, inverse, moment, inverse)
    return float(np.sqrt(linear)), float(np.degrees(np.sqrt(angular)))
