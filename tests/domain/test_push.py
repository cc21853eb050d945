"""Push detection and re-zeroing (PushDetector), and the trajectory generator gated by it."""

import casadi as ca
import numpy as np
import pytest

from zerog_fmu.blocks.domain.push import PushDetector
from zerog_fmu.blocks.domain.rigidbody import bias_wrench, lu_solve, spatial_inertia
from zerog_fmu.blocks.domain.spacecraft import (
    PROTOTYPE_INERTIA,
    SATELLITE_INERTIA,
    FreeFloatingSpacecraft,
    TrajectoryGenerator,
)
from zerog_fmu.compiler.blocksim import simulate_block

H = 1e-3
NOISE = np.array([0.2, 0.2, 0.2, 0.05, 0.05, 0.05])  # N, N m: the JR3's, at the centre of mass


def quiet_readings(n: int, bias: np.ndarray, seed: int = 1) -> np.ndarray:
    return bias + NOISE * np.random.default_rng(seed).standard_normal((n, 6))


def test_at_rest_nothing_is_pushed_and_the_offset_is_found():
    """A constant residual offset under JR3-class noise: never a push, the generator gets zero,
    and the bias estimate converges to the offset within the averaging's deviation."""
    offset = np.array([0.3, -0.2, 0.1, 2e-4, -3e-4, 1e-4])
    n = 40_000
    out = simulate_block(PushDetector(tau_bias=5.0), n, H, {"fe_est": quiet_readings(n, offset)})
    assert np.all(out["pushed"] == 0) and np.all(out["wrench"] == 0)
    spread = NOISE * np.sqrt(H / (2 * 5.0))  # the deviation of a first-order average over 5 s
    assert np.all(np.abs(out["bias"][-1] - offset) < 4 * spread + 1e-3 * np.abs(offset))
    assert out["quiet_time"][-1, 0] == pytest.approx((n - 1) * H + 1e9)


def lagged_pulse(n: int, start: float, length: float, size: float, tau: float = 0.02) -> np.ndarray:
    """A rectangular pulse through a first-order lag, as the scenarios' pushes rise and fall."""
    t = np.arange(n) * H
    raw = np.where((t >= start) & (t < start + length), size, 0.0)
    out, y = np.zeros(n), 0.0
    a = 1 - np.exp(-H / tau)
    for k in range(n):
        out[k] = y
        y += a * (raw[k] - y)
    return out


def test_a_push_keeps_its_impulse_and_only_its_own_component_is_pushed():
    n = 6000
    push = lagged_pulse(n, 1.0, 0.2, 30.0)
    fe = quiet_readings(n, np.zeros(6), seed=2)
    fe[:, 1] += push
    out = simulate_block(PushDetector(hold=2.0), n, H, {"fe_est": fe})
    pushed = out["pushed"]
    assert np.all(pushed[:, [0, 2, 3, 4, 5]] == 0)
    on = np.flatnonzero(pushed[:, 1])
    assert 1.0 < on[0] * H < 1.025  # detected within 25 ms
    # the push is handed over whole: its impulse, with the part before detection, to 0.2 %
    impulse = push.sum() * H
    assert out["wrench"][:, 1].sum() * H == pytest.approx(impulse, rel=2e-3)
    # the feed-forward output has the push without the hand-over's one-step impulse
    assert np.abs(out["push"][:, 1]).max() < 31 and out["push"][on[0], 1] < out["wrench"][on[0], 1] - 5
    # and the hand-over is spread (tau_release), not a one-step impulse
    assert np.abs(out["wrench"][:, 1]).max() < 100  # in one step it would be about 700 N
    # it ends when the filtered push, below the threshold, has died into the noise (changes
    # sign): well before `hold`, soon after the push (its 20 ms lag, the detector's 50 ms)
    end = on[-1] * H
    assert 1.2 + 0.1 < end < 1.2 + 0.6
    assert np.all(np.diff(on) == 1)  # one push, not a chatter of detections
    # and with `hold` 0 it ends as the filtered push falls below the threshold
    short = simulate_block(PushDetector(hold=0.0), n, H, {"fe_est": fe})
    assert np.flatnonzero(short["pushed"][:, 1])[-1] * H < end


def test_a_slow_push_below_the_threshold_most_of_its_time_keeps_its_impulse():
    """A hand-like push (0.6 s, smoothed by two lags of 0.3 s, seed 2.2) peaking at twice the
    threshold: the part before its detection comes with the pending impulse, the tail is kept
    until it has died into the noise."""
    n = 8000
    push = lagged_pulse(n, 1.0, 0.6, 0.68, tau=0.3)
    push = np.convolve(push, (1 - np.exp(-H / 0.3)) * np.exp(-H / 0.3) ** np.arange(n))[:n]  # the second lag
    fe = quiet_readings(n, np.zeros(6), seed=3)
    fe[:, 4] += push
    out = simulate_block(PushDetector(), n, H, {"fe_est": fe})
    assert push.max() == pytest.approx(0.43, abs=0.01)
    assert out["wrench"][:, 4].sum() * H == pytest.approx(push.sum() * H, rel=0.02)
    assert np.all(out["pushed"][:, [0, 1, 2, 3, 5]] == 0)


def test_a_jolt_of_the_prototype_is_not_a_push():
    """A joint's reversal jolts the prototype: 1.5 N m for 10 ms in its own inertial reaction. It
    stays above the threshold for less than a ``confirm`` of 30 ms and is not integrated; without
    the confirmation (the default) it would be."""
    n = 1500
    fe = quiet_readings(n, np.zeros(6), seed=4)
    fe[1000:1010, 5] += 1.5
    out = simulate_block(PushDetector(confirm=0.03), n, H, {"fe_est": fe})
    assert np.all(out["pushed"] == 0) and np.all(out["wrench"] == 0)
    eager = simulate_block(PushDetector(), n, H, {"fe_est": fe})
    assert eager["pushed"][:, 5].any()


def test_switched_off_it_passes_everything_through():
    n = 500
    fe = quiet_readings(n, np.ones(6))
    out = simulate_block(PushDetector(enable=0.0), n, H, {"fe_est": fe})
    assert np.array_equal(out["wrench"], fe) and np.all(out["pushed"] == 1)
    assert np.all(out["bias"] == 0)


def test_lu_solve_equals_numpy():
    rng = np.random.default_rng(4)
    M = np.diag(rng.uniform(1, 5, 6)) + 0.2 * rng.standard_normal((6, 6))
    B = rng.standard_normal((6, 2))
    assert np.allclose(
        np.asarray(lu_solve(ca.DM(M), ca.DM(B))), np.linalg.solve(M, B), rtol=1e-12, atol=1e-14
    )


R0 = np.array([[0.0, -1.0, 0.0], [0.6, 0.0, -0.8], [0.8, 0.0, 0.6]])
V0 = np.array([0.05, -0.02, 0.01, 0.3, -0.2, 0.5])


def test_gated_generator_is_1_3_when_all_is_pushed_and_free_when_nothing_is():
    n = 400
    wrench = np.random.default_rng(6).standard_normal((n, 6)) * [20, 20, 20, 2, 2, 2]
    plain = simulate_block(TrajectoryGenerator(R0=R0, v0=V0), n, H, {"wrench": wrench})
    gated = TrajectoryGenerator(R0=R0, v0=V0, gated=1)
    all_on = simulate_block(gated, n, H, {"wrench": wrench, "pushed": np.ones(6)})
    assert np.allclose(all_on["v"], plain["v"], rtol=0, atol=1e-12)
    none = simulate_block(gated, n, H, {"wrench": wrench, "pushed": np.zeros(6)})
    free = simulate_block(FreeFloatingSpacecraft(R0=R0, v0=V0), n, H, {"fe": np.zeros(6)})
    assert np.allclose(none["v"], free["v"], rtol=0, atol=1e-12)
    assert np.allclose(none["R"], free["R"], rtol=0, atol=1e-12)


def test_gated_generator_solves_the_mixed_equation():
    """Pushed force x and moment z only: (Ms - S Mp) v' = S w - (Cs - S Cp) v, checked in numpy."""
    w_in = np.array([12.0, -5.0, 3.0, 0.4, -0.7, 1.1])
    S = np.diag([1.0, 0, 0, 0, 0, 1.0])
    gen = TrajectoryGenerator(R0=R0, v0=V0, gated=1)
    acc = simulate_block(gen, 1, H, {"wrench": w_in, "pushed": np.diag(S)})["v_dot"][0]
    Is, Ip = R0 @ SATELLITE_INERTIA @ R0.T, R0 @ PROTOTYPE_INERTIA @ R0.T
    z = ca.DM.zeros(3)
    Ms, Mp = (np.asarray(spatial_inertia(m, z, ca.DM(I))) for m, I in ((150.0, Is), (9.0, Ip)))
    Cs, Cp = (
        np.asarray(bias_wrench(m, z, ca.DM(I), ca.DM(V0[3:]))).ravel() for m, I in ((150.0, Is), (9.0, Ip))
    )
    expected = np.linalg.solve(Ms - S @ Mp, S @ w_in - (Cs - S @ Cp))
    assert np.allclose(acc, expected, rtol=1e-12, atol=1e-15)


def test_a_smooth_push_keeps_its_long_tail_under_the_prototypes_vibration_with_a_slow_tail_filter():
    """A smooth push's exponential tail (0.5 N m decaying with 0.35 s, as the smooth scenario's)
    under the prototype's ringing (0.3 N m at 30 Hz, larger than the tail within 0.2 s): the
    detector's own 50 ms filter lets the ringing change its sign early and the rest of the tail
    is lost; a tail judged on r low-passed with 0.5 s (``tau_tail``) keeps the impulse."""
    n = 8000
    t = np.arange(n) * H
    push = np.where(t < 1.0, 0.0, np.where(t < 1.5, 0.5, 0.5 * np.exp(-(t - 1.5) / 0.35)))
    fe = np.zeros((n, 6))
    fe[:, 5] = push + 0.3 * np.sin(2 * np.pi * 30 * t)
    impulse = push.sum() * H
    fast = simulate_block(PushDetector(), n, H, {"fe_est": fe})
    slow = simulate_block(PushDetector(tau_tail=np.full(6, 0.5)), n, H, {"fe_est": fe})
    assert fast["wrench"][:, 5].sum() * H < 0.98 * impulse
    assert slow["wrench"][:, 5].sum() * H == pytest.approx(impulse, rel=5e-3)
    # one push each, the slow tail the longer, within `hold` (2 s) of falling below the threshold
    for out in (fast, slow):
        on = np.flatnonzero(out["pushed"][:, 5])
        assert np.all(np.diff(on) == 1)
    assert np.flatnonzero(fast["pushed"][:, 5])[-1] < np.flatnonzero(slow["pushed"][:, 5])[-1] <= 4000
