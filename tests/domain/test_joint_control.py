"""Adaptive backstepping joint controller (1.8)-(1.9): closed loop on the nominal hydraulic joint,
its adaptation laws, switches and the guard on the Q estimate."""

import math

import casadi as ca
import numpy as np
import pytest

from zerog_fmu.blocks.continuous import FilteredDerivative
from zerog_fmu.blocks.domain.hydraulics import HydraulicJoint
from zerog_fmu.blocks.domain.joint_control import AdaptiveTorqueLoop, AdaptiveVelocityLoop
from zerog_fmu.compiler.blocksim import simulate_block

from .loop import Loop

H = 1e-3


def wd(t):
    return 0.2 * ca.sin(0.5 * t) + 0.1 * ca.sin(1.3 * t)


def wd_dot(t):
    return 0.1 * ca.cos(0.5 * t) + 0.13 * ca.cos(1.3 * t)


def joint_loop(enable=1.0, adapt=1.0, plant=None):
    """The seed's joint controller (Fig. 4.5) around the nominal joint: m = 20, g = 300, c = 150,
    Fc = 200, Q = 6.4e4, P = 5.7e4, L = 24, against initial estimates m 10, c 100, Fc 50, g 0,
    Q 5e4, P 5e4, L 20."""
    blocks = {
        "plant": plant or HydraulicJoint(tau_max=5000.0, w_max=10.0),
        "vel": AdaptiveVelocityLoop(),
        "deriv": FilteredDerivative(a=3 * math.pi),
        "torque": AdaptiveTorqueLoop(),
    }
    wires = {
        "plant.u": "torque.u",
        "plant.tau_ext": 0.0,
        "vel.wd": wd,
        "vel.wd_dot": wd_dot,
        "vel.w": "plant.w",
        "vel.tau_ext": 0.0,
        "vel.tau_g": 0.0,
        "vel.enable": enable,
        "vel.adapt": adapt,
        "vel.compensate": 1.0,
        "vel.rest": 0.0,
        "deriv.u": "vel.tauId",
        "torque.tauId": "vel.tauId",
        "torque.tauId_dot": "deriv.y",
        "torque.tauI": "plant.tauI",
        "torque.w": "plant.w",
        "torque.enable": enable,
        "torque.adapt": adapt,
    }
    logs = ["plant.w", "plant.tauI", "vel.wd", "vel.tauId", "vel.estimates", "torque.estimates", "torque.u"]
    return Loop(H, blocks, wires, logs)


def windows(x, seconds):
    n = int(seconds / H)
    return [x[i : i + n] for i in range(0, len(x) - n + 1, n)]


def test_tracking_error_decays_and_estimates_stay_bounded_on_the_nominal_joint():
    out = joint_loop().run(60_000)
    e = out["plant.w"][:, 0] - out["vel.wd"][:, 0]
    e_tau = out["plant.tauI"][:, 0] - out["vel.tauId"][:, 0]
    rms = [float(np.sqrt(np.mean(w**2))) for w in windows(e, 10)]
    rel = [
        np.linalg.norm(a) / np.linalg.norm(b)
        for a, b in zip(windows(e, 10), windows(out["vel.wd"][:, 0], 10))
    ]
    rel_tau = [
        np.linalg.norm(a) / np.linalg.norm(b)
        for a, b in zip(windows(e_tau, 10), windows(out["vel.tauId"][:, 0], 10))
    ]
    print("\nwindow  rms(w - wd) [rad/s]  |e|/|wd|  |tauI - tauId|/|tauId|")
    for i, (r, q, t) in enumerate(zip(rms, rel, rel_tau)):
        print(f"{10 * i:3d}-{10 * i + 10:3d} s  {r:.4f}  {q:.3f}  {t:.4f}")
    assert rms[-1] < 0.5 * rms[0]
    assert max(rms[-3:]) < 0.6 * rms[0]  # and it stays down
    assert rel[-1] < 0.05 and max(rel_tau[1:]) < 0.01
    est = np.hstack([out["vel.estimates"], out["torque.estimates"]])
    assert np.all(np.isfinite(est))
    lo = np.r_[AdaptiveVelocityLoop().p["theta_min"], AdaptiveTorqueLoop().p["theta_min"]]
    hi = np.r_[AdaptiveVelocityLoop().p["theta_max"], AdaptiveTorqueLoop().p["theta_max"]]
    assert np.all(est[1000:] > lo) and np.all(est[1000:] < hi)  # bounded, and not by the projection
    last = est[-20_000:]
    assert np.all(np.ptp(last, axis=0) < 0.5 * np.abs(last).mean(axis=0) + 1e-9)  # settled, no drift
    assert np.abs(out["torque.u"]).max() <= 1.0


def test_disabled_joint_commands_nothing_and_freezes_its_estimates():
    out = joint_loop(enable=0.0).run(2000)
    assert np.all(out["torque.u"] == 0)
    assert np.all(out["vel.estimates"] == AdaptiveVelocityLoop().p["theta0"])
    assert np.all(out["torque.estimates"] == AdaptiveTorqueLoop().p["theta0"])


def test_frozen_adaptation_keeps_estimates_but_still_controls():
    out = joint_loop(adapt=0.0).run(2000)
    assert np.all(out["vel.estimates"] == AdaptiveVelocityLoop().p["theta0"])
    assert np.all(out["torque.estimates"] == AdaptiveTorqueLoop().p["theta0"])
    assert np.abs(out["torque.u"]).max() > 1e-3


def test_velocity_loop_law_one_step():
    """tauId of (1.8) and one Euler step of the adaptation laws, computed here by hand."""
    vel = AdaptiveVelocityLoop()
    ins = {
        "wd": 0.3,
        "wd_dot": -0.4,
        "w": 0.25,
        "tau_ext": 40.0,
        "tau_g": 120.0,
        "enable": 1,
        "adapt": 1,
        "compensate": 1,
        "rest": 0,
    }
    out = simulate_block(vel, 2, H, ins)
    p = {k: np.asarray(v, float) for k, v in vel.p.items()}
    m, c, Fc, g = p["theta0"]
    K1 = p["K1_min"] + (p["K1_max"] - p["K1_min"]) * math.exp(-0.3 / p["w_K1"])
    e = 0.25 - 0.3
    s = math.tanh(p["b"] * 0.25)
    tau = m * -0.4 + c * 0.3 + g + 120.0 + Fc * s - 40.0 - K1 * e
    assert out["tauId"][0, 0] == pytest.approx(tau, rel=1e-12)
    assert out["K1"][0, 0] == pytest.approx(K1, rel=1e-12)
    rates = np.array([-p["lm"] * -0.4 * e, -p["lc"] * 0.3 * e, -p["lF"] * s * e, -p["lg"] * e])
    assert np.allclose(out["estimates"][1], p["theta0"] + H * rates, rtol=1e-12)
    no_comp = simulate_block(vel, 1, H, {**ins, "compensate": 0})
    assert no_comp["tauId"][0, 0] - out["tauId"][0, 0] == pytest.approx(40.0, rel=1e-12)


@pytest.mark.parametrize("how", ["switch", "rest_rate"])
def test_velocity_loop_at_rest_leaves_out_the_coulomb_term_and_adapts_only_g(how):
    """Held at rest (the rest switch, or |wd| below rest_rate): tauId of (1.8) without the
    Coulomb term Fc^ tanh(b w), m^, c^, Fc^ unchanged (no sigma leak here), g^ one Euler step of
    -lg e; by hand."""
    vel = AdaptiveVelocityLoop(rest_rate=0.001 if how == "rest_rate" else 0.0)
    wd, w = 0.0005, -0.004  # creep against a desired rate below the threshold
    ins = {
        "wd": wd,
        "wd_dot": 0.0,
        "w": w,
        "tau_ext": 0.0,
        "tau_g": 10.0,
        "enable": 1,
        "adapt": 1,
        "compensate": 0,
        "rest": 1 if how == "switch" else 0,
    }
    out = simulate_block(vel, 2, H, ins)
    p = {k: np.asarray(v, float) for k, v in vel.p.items()}
    m, c, Fc, g = p["theta0"]
    assert Fc != 0
    K1 = p["K1_min"] + (p["K1_max"] - p["K1_min"]) * math.exp(-wd / p["w_K1"])
    assert out["tauId"][0, 0] == pytest.approx(c * wd + g + 10.0 - K1 * (w - wd), rel=1e-12)
    expected = p["theta0"] + H * np.array([0.0, 0.0, 0.0, -p["lg"] * (w - wd)])
    assert np.array_equal(out["estimates"][1][:3], p["theta0"][:3])
    assert out["estimates"][1][3] == pytest.approx(expected[3], rel=1e-12)
    moving = simulate_block(vel, 2, H, {**ins, "rest": 0, "wd": 0.01})
    assert not np.array_equal(moving["estimates"][1][:3], p["theta0"][:3])  # the laws act again


def test_K1_is_scheduled_on_the_desired_speed():
    vel = AdaptiveVelocityLoop(K1_min=100.0, K1_max=500.0, w_K1=0.1)
    speeds = np.array([0.0, 0.1, -0.1, 1.0])
    ins = {
        "wd": speeds,
        "wd_dot": 0.0,
        "w": 0.0,
        "tau_ext": 0.0,
        "tau_g": 0.0,
        "enable": 1,
        "adapt": 0,
        "compensate": 0,
        "rest": 0,
    }
    K1 = simulate_block(vel, 4, H, ins)["K1"][:, 0]
    assert K1 == pytest.approx(
        [500.0, 100 + 400 / math.e, 100 + 400 / math.e, 100 + 400 * math.exp(-10)], rel=1e-12
    )


def test_torque_loop_command_and_the_guard_on_Q():
    loop = AdaptiveTorqueLoop(u_max=10.0)
    p = {k: np.asarray(v, float) for k, v in loop.p.items()}
    Q, P, L = p["theta0"]
    ins = {"tauId": 100.0, "tauId_dot": 50.0, "tauI": 80.0, "w": 0.2, "enable": 1, "adapt": 1}
    out = simulate_block(loop, 2, H, ins)
    u = (P * 0.2 + L * 80.0 - p["K2"] * (80.0 - 100.0) + 50.0) / Q
    assert out["u"][0, 0] == pytest.approx(u, rel=1e-12)
    eps = 80.0 - 100.0
    rates = np.array([p["lQ"] * u * eps, -p["lP"] * 0.2 * eps, -p["lL"] * 80.0 * eps])
    assert np.allclose(out["estimates"][1], p["theta0"] + H * rates, rtol=1e-12)
    # Persistently u > 0 with tauI below tauId drives Q^ down: the projection stops it at Q_min.
    guarded = AdaptiveTorqueLoop(lQ=1e7)
    out = simulate_block(guarded, 3000, H, {**ins, "tauI": 0.0, "w": 0.0})
    Q_min = float(guarded.p["theta_min"][0])
    assert out["estimates"][:, 0].min() == Q_min
    assert np.all(np.isfinite(out["u"])) and np.abs(out["u"]).max() <= 1.0


def test_bad_estimate_bounds_are_refused():
    from zerog_fmu.blocks.core import BlockError

    with pytest.raises(BlockError, match="Q_min"):
        AdaptiveTorqueLoop(theta_min=np.array([0.0, 0.0, 0.0]))
    with pytest.raises(BlockError, match="theta_min <= theta0 <= theta_max"):
        AdaptiveVelocityLoop(theta0=np.array([-1.0, 0, 0, 0]))


# --- robust adaptation (Ioannou & Sun): dead zone, sigma-modification, freezing --------------------


def steady_inputs(w) -> dict:
    """The velocity loop at a constant desired rate 0.3 rad/s and acceleration 0.5 rad/s^2, no
    external torque, adapting: the measured rate w decides the error."""
    return {
        "wd": 0.3,
        "wd_dot": 0.5,
        "w": w,
        "tau_ext": 0.0,
        "tau_g": 0.0,
        "enable": 1,
        "adapt": 1,
        "compensate": 0,
        "rest": 0,
    }


def test_inside_the_dead_zone_the_estimates_do_not_move():
    """Velocity errors within +-dead_zone (noise) leave every estimate where it is."""
    vel = AdaptiveVelocityLoop(dead_zone=np.full(4, 0.01))
    rng = np.random.default_rng(2)
    n = 3000
    w = 0.3 + rng.uniform(-0.0099, 0.0099, n)
    ins = steady_inputs(w)
    out = simulate_block(vel, n, H, ins)
    assert np.all(out["estimates"] == vel.p["theta0"])
    # outside it, the law sees e - dead_zone: one step with e = 0.03 moves g^ by -lg (0.03 - 0.01) h
    out = simulate_block(vel, 2, H, {**ins, "w": 0.33})
    assert out["estimates"][1, 3] == pytest.approx(-float(vel.p["lg"]) * 0.02 * H, rel=1e-9)


def test_sigma_modification_returns_an_estimate_to_its_prior_at_rate_sigma():
    """Driven away from theta0, then with no error: theta - theta0 decays as (1 - sigma h)^k."""
    sigma = np.array([0.5, 0.0, 0.0, 2.0])
    vel = AdaptiveVelocityLoop(sigma=sigma)
    n1, n2 = 500, 1500
    w = np.r_[np.full(n1, 0.35), np.full(n2, 0.3)]  # e = 0.05, then 0
    ins = steady_inputs(w)
    est = simulate_block(vel, n1 + n2, H, ins)["estimates"]
    theta0 = vel.p["theta0"]
    away = est[n1] - theta0
    assert np.all(np.abs(away[[0, 3]]) > 1)
    k = np.arange(n2)
    for i in (0, 3):
        assert np.allclose(est[n1:, i] - theta0[i], away[i] * (1 - sigma[i] * H) ** k, rtol=1e-9)
    assert np.all(est[n1:, 1] == est[n1, 1])  # no sigma, no error: c^ stays


def test_without_excitation_an_estimate_is_frozen():
    """|u| below its excitation threshold freezes Q^ (the regressor of its law), P^ likewise with
    |w|; L^ (threshold 0) still adapts."""
    loop = AdaptiveTorqueLoop(excitation=np.array([0.5, 0.3, 0.0]), u_max=10.0)
    ins = {"tauId": 100.0, "tauId_dot": 0.0, "tauI": 99.0, "w": 0.2, "enable": 1, "adapt": 1}
    out = simulate_block(loop, 200, H, ins)
    assert np.all(np.abs(out["u"]) < 0.5)
    est = out["estimates"]
    assert np.all(est[:, 0] == loop.p["theta0"][0]) and np.all(est[:, 1] == loop.p["theta0"][1])
    assert est[-1, 2] != loop.p["theta0"][2]


def noisy_joint_loop(robust: bool, steps: int) -> dict:
    """An Azimuth-like joint with the Master's gains at rest (wd = 0) under the rate sensor's
    0.005 rad/s noise through the seed's rate filter: no excitation, only noise."""
    from zerog_fmu.blocks.domain.sensors import JumpFilter, RateSensor

    gains = {"K2": 400.0, "lQ": 6400.0, "lP": 3860.0, "theta0": np.array([65600.0, 58700.0, 16.0])}
    modifications = {
        "sigma": np.full(3, 0.02),
        "dead_zone": np.full(3, 13.0),
        "excitation": np.array([0.1, 0.05, 0.0]),
    }
    torque = AdaptiveTorqueLoop(**gains, **(modifications if robust else {}))
    velocity = AdaptiveVelocityLoop(
        K1_min=3760.0,
        K1_max=5640.0,
        lm=7673.0,
        lc=7673.0,
        lF=76730.0,
        lg=76730.0,
        theta0=np.array([37.6, 160.0, 0.0, 0.0]),
        **({"dead_zone": np.array([0.003, 0.003, 0.003, 0.0])} if robust else {}),
    )
    blocks = {
        "plant": HydraulicJoint(m=47.0, g=0.0, c=200.0, Fc=150.0, Q=8.2e4, P=7.34e4, L=20.0, tauI0=0.0),
        "rate": RateSensor(width=1, sigma=0.005, jump_mask=np.array([0.0]), seed=3),
        "filter": JumpFilter(width=1),
        "vel": velocity,
        "deriv": FilteredDerivative(a=3 * math.pi),
        "torque": torque,
    }
    wires = {
        "plant.u": "torque.u",
        "plant.tau_ext": 0.0,
        "rate.w": "plant.w",
        "filter.u": "rate.w_meas",
        "vel.wd": 0.0,
        "vel.wd_dot": 0.0,
        "vel.w": "filter.y",
        "vel.tau_ext": 0.0,
        "vel.tau_g": 0.0,
        "vel.enable": 1.0,
        "vel.adapt": 1.0,
        "vel.compensate": 0.0,
        "vel.rest": 0.0,
        "deriv.u": "vel.tauId",
        "torque.tauId": "vel.tauId",
        "torque.tauId_dot": "deriv.y",
        "torque.tauI": "plant.tauI",
        "torque.w": "filter.y",
        "torque.enable": 1.0,
        "torque.adapt": 1.0,
    }
    return Loop(H, blocks, wires, ["torque.estimates", "torque.u", "plant.q"]).run(steps)


def test_at_rest_under_noise_the_seeds_law_drifts_and_the_robust_one_does_not():
    """The long-run failure of the seed's laws (the valve gain estimate falling to its floor), in
    one joint: at rest, with only the rate sensor's noise, Q^ drifts down with the seed's law and
    stays within 5 % of its start with the robust modifications."""
    n = 120_000
    seed = noisy_joint_loop(False, n)["torque.estimates"][:, 0]
    robust = noisy_joint_loop(True, n)
    Q = robust["torque.estimates"][:, 0]
    Q0 = 65600.0
    print(f"\nQ^ after {n * H:.0f} s at rest: seed's law {seed[-1] / Q0:.3f} Q0, robust {Q[-1] / Q0:.3f} Q0")
    assert seed[-1] < 0.8 * Q0
    assert np.all(np.abs(Q / Q0 - 1) < 0.05)
