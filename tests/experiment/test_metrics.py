"""The experiment's figures of merit against hand computations, closed forms and independent
implementations; the ideal spacecraft (1.1) they compare with against closed-form motion and the
block library's spacecraft; the estimates' bounds found in the shipped closed loop."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from zerog_fmu.blocks.domain.spacecraft import FreeFloatingSpacecraft
from zerog_fmu.compiler.blocksim import simulate_block
from zerog_fmu.compiler.flatten import flatten
from zerog_fmu.core.diagnostics import Diagnostics
from zerog_fmu.lab import metrics as mt
from zerog_fmu.lab.estimates import find_estimates
from zerog_fmu.lab.experiment import experiment_diagram
from zerog_fmu.lab.ideal import Spacecraft, ideal_motion
from zerog_fmu.lab.scorecard import DEAD_BAND, DEFINITIONS, SIGNALS, compute_metrics


def test_relative_error_is_the_ratio_of_norms_over_the_run():
    desired = np.array([[1.0, 0.0], [0.0, 2.0], [2.0, 2.0]])
    actual = np.array([[0.0, 0.0], [0.0, 2.0], [2.0, 1.0]])
    # errors 1, 0, 0, 0, 0, 1 -> sqrt(2); desired 1 + 4 + 4 + 4 -> sqrt(13)
    assert mt.relative_error(actual, desired) == pytest.approx(math.sqrt(2 / 13), rel=1e-15)
    assert mt.per_column_error(actual, desired) == pytest.approx([math.sqrt(1 / 5), math.sqrt(1 / 8)])
    assert math.isnan(mt.relative_error(np.ones(3), np.zeros(3)))
    with pytest.raises(ValueError, match="shapes"):
        mt.relative_error(np.ones((3, 2)), np.ones((3, 3)))


def test_pointwise_error_averages_where_the_desired_signal_is_not_negligible():
    desired = np.array([[3.0, 4.0], [0.3, 0.4], [0.0, 0.01], [6.0, 8.0]])  # norms 5, 0.5, 0.01, 10
    actual = np.array([[3.0, 3.0], [0.0, 0.0], [5.0, 5.0], [6.0, 8.0]])
    # threshold 0.1 * 10 = 1: samples 0 (error 1 / 5) and 3 (error 0) count
    assert mt.mean_pointwise_error(actual, desired, 0.1) == pytest.approx(0.1, rel=1e-15)
    # threshold 0.04 * 10 = 0.4 admits sample 1 too (error 0.5 / 0.5 = 1)
    assert mt.mean_pointwise_error(actual, desired, 0.04) == pytest.approx((0.2 + 1.0 + 0.0) / 3)


def test_kinetic_error_weights_linear_and_angular_velocity_by_the_inertia():
    m, I = 150.0, np.diag([4.0, 5.0, 2.0])
    R = np.tile(np.eye(3).reshape(1, 9), (2, 1))
    M = mt.spacecraft_metric(m, I, R)
    ideal = np.array([[0.1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0.2, 0]])
    assert mt.kinetic_error(ideal, ideal, M) == 0
    assert mt.kinetic_error(1.07 * ideal, ideal, M) == pytest.approx(0.07, rel=1e-12)
    # an angular error of 0.1 rad/s about z where the body moves at 0.1 m/s and 0.2 rad/s about y
    wrong = ideal + np.array([[0, 0, 0, 0, 0, 0.1], [0, 0, 0, 0, 0, 0]])
    expected = math.sqrt(2.0 * 0.1**2 / (m * 0.1**2 + 5.0 * 0.2**2))
    assert mt.kinetic_error(wrong, ideal, M) == pytest.approx(expected, rel=1e-12)
    # the metric turns with the body: a rotation by 90 deg about x swaps the y and z inertias
    Rx = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    Mr = mt.spacecraft_metric(m, I, Rx.reshape(1, 9))
    assert np.allclose(Mr[0, 3:, 3:], np.diag([4.0, 2.0, 5.0]))
    # an ideal body at rest (the rounding a free body keeps after its pushes) has no relative error
    rest = np.full((2, 6), 1e-13)
    assert math.isnan(mt.kinetic_error(rest + 1e-3, rest, M)) and math.isnan(mt.relative_error(rest, rest))
    slow = np.full((2, 6), 1e-8)  # slow, not at rest: measured
    assert mt.kinetic_error(2 * slow, slow, M) == pytest.approx(1.0, rel=1e-12)


def test_smoothing_keeps_slow_signals_and_removes_vibration():
    h = 1e-3
    t = np.arange(0, 10, h)
    slow = 0.05 * np.sin(2 * np.pi * 0.2 * t)
    fast = 0.01 * np.sin(2 * np.pi * 40 * t)
    out = mt.smoothed(np.column_stack([slow + fast, np.ones_like(t)]), h, 2.0)
    inner = slice(1000, -1000)
    assert np.abs(out[inner, 0] - slow[inner]).max() < 2e-4  # 40 Hz at -52 dB, 0.2 Hz untouched
    assert np.allclose(out[:, 1], 1.0)


def test_rotation_angle_against_scipy_from_tiny_to_half_turn_angles():
    rng = np.random.default_rng(2)
    axes = rng.normal(size=(6, 3))
    angles = np.array([1e-9, 1e-4, 0.3, 1.5, 3.0, math.pi - 1e-7])
    rotvec = axes / np.linalg.norm(axes, axis=1)[:, None] * angles[:, None]
    R_ref = Rotation.random(6, random_state=3)
    R = Rotation.from_rotvec(rotvec) * R_ref  # R R_ref^T = Rot(rotvec)
    got = mt.rotation_angle(R.as_matrix().reshape(6, 9), R_ref.as_matrix())
    assert got == pytest.approx(angles, rel=1e-6, abs=1e-12)
    assert got == pytest.approx((R * R_ref.inv()).magnitude(), rel=1e-6, abs=1e-12)


def schmitt_reversals(u, band):
    """An independent count: a two-state Schmitt trigger stepped sample by sample."""
    state, count = 0, 0
    for x in u:
        new = 1 if x > band else -1 if x < -band else state
        if state and new != state:
            count += 1
        state = new
    return count


def test_valve_reversals_count_sign_changes_across_the_dead_band():
    h, T = 1e-3, 10.0
    t = np.arange(0, T, h)
    rng = np.random.default_rng(4)
    sine = 0.3 * np.sin(2 * np.pi * 1.5 * t + 0.1)  # 2 x 1.5 reversals per second
    dither = 0.9 * DEAD_BAND * np.sign(np.sin(2 * np.pi * 200 * t))  # flips at 400 /s, inside the band
    u = np.column_stack([sine, sine + dither, dither, np.full_like(t, 0.5), rng.normal(0, 0.05, len(t))])
    got = mt.reversals_per_second(u, T, DEAD_BAND)
    assert got[0] == pytest.approx(3.0, abs=0.1) and got[1] == pytest.approx(3.0, abs=0.1)
    assert got[2] == 0 and got[3] == 0
    assert got[4] == pytest.approx(schmitt_reversals(u[:, 4], DEAD_BAND) / T, rel=1e-12) and got[4] > 50


def test_fraction_at_bounds_of_a_clipped_ramp():
    x = np.clip(np.linspace(-2.0, 2.0, 4001), -1.0, 1.5)[:, None] * np.array([1.0, 1.0])
    got = mt.fraction_at_bounds(x, [-1.0, -np.inf], [1.5, np.inf])
    # x <= -1 on [-2, -1] (1001 samples), x >= 1.5 on [1.5, 2] (501 samples); no bound for column 2
    assert got[0] == pytest.approx(1502 / 4001, rel=1e-12) and got[1] == 0.0


CRAFT = Spacecraft(150.0, np.diag([4.48, 4.48, 2.71]))


def test_ideal_spacecraft_under_a_constant_force_and_a_principal_torque():
    """(1.1) in closed form: v = F t / m, p = F t^2 / 2m, w = N t / I about a principal axis."""
    h, n = 1e-3, 2001
    R0 = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)  # the prototype at the home pose
    fe = np.tile([12.0, -6.0, 3.0, 0.0, 0.0, 0.9], (n, 1))
    motion = ideal_motion(fe, CRAFT, h, R0, [1.0, 2.0, 3.0])
    t = np.arange(n) * h
    assert np.allclose(motion["v"][:, :3], np.outer(t, fe[0, :3]) / 150.0, atol=1e-12)
    assert np.allclose(motion["p"], [1.0, 2.0, 3.0] + np.outer(t**2, fe[0, :3]) / 300.0, atol=1e-12)
    # world z is the body's y axis at this attitude (R0 e_y = e_z): inertia 4.48 about it
    assert np.allclose(motion["v"][:, 5], 0.9 * t / 4.48, atol=1e-10)
    assert np.abs(motion["v"][:, 3:5]).max() < 1e-12


def test_ideal_spacecraft_spins_freely_as_an_axisymmetric_body():
    """Torque-free after a push: the angular momentum stays in world axes and the body rate turns
    about the symmetry axis at (I3 - I1) / I1 w3 (Euler's closed form)."""
    h, n = 1e-3, 20001
    fe = np.zeros((n, 6))
    fe[:200, 3:] = [0.4, 0.0, 0.6]  # 0.2 s of torque from rest
    m = ideal_motion(fe, CRAFT, h)
    R = m["R"].reshape(-1, 3, 3)
    I_world = R @ CRAFT.inertia @ R.transpose(0, 2, 1)
    L = np.einsum("kij,kj->ki", I_world, m["v"][:, 3:])
    assert np.allclose(L[201:], [0.08, 0.0, 0.12], atol=1e-9)
    w_body = np.einsum("kji,kj->ki", R, m["v"][:, 3:])
    w3 = w_body[-1, 2]
    rate = (2.71 - 4.48) / 4.48 * w3
    phase = np.unwrap(np.arctan2(w_body[201:, 1], w_body[201:, 0]))
    assert np.polyfit(np.arange(len(phase)) * h, phase, 1)[0] == pytest.approx(rate, rel=1e-6)
    assert np.allclose(np.einsum("kij,kil->kjl", R, R)[-1], np.eye(3), atol=1e-9)  # still a rotation


def test_ideal_spacecraft_equals_the_block_library_spacecraft():
    h, n = 1e-3, 3000
    fe = np.zeros((n, 6))
    fe[100:400] = [10.0, -5.0, 3.0, 0.5, -0.4, 0.9]
    fe[1000:1200] = [-3.0, 2.0, 1.0, -0.2, 0.7, 0.1]
    R0, p0 = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix(), np.array([1.0, 0.2, 0.5])
    ours = ideal_motion(fe, CRAFT, h, R0, p0)
    block = simulate_block(FreeFloatingSpacecraft(m=150.0, I=CRAFT.inertia, R0=R0, p0=p0), n, h, {"fe": fe})
    for k, tol in (("v", 1e-13), ("R", 1e-13), ("p", 1e-12)):
        assert np.abs(ours[k] - block[k]).max() < tol, k


def synthetic_run(n=400, h=1e-3, seed=5):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * h
    fe = np.zeros((n, 6))
    fe[50:250] = [30.0, 0, -20.0, 0, 1.0, 0]
    signals = {
        "t": t,
        "fe": fe,
        "attitude": np.tile(np.eye(3).reshape(1, 9), (n, 1)),
        "q_true": np.zeros((n, 6)),
        "p_true": np.zeros((n, 3)),
    }
    for name, (width, _) in SIGNALS.items():
        signals.setdefault(name, rng.normal(size=(n, width)))
    return signals


def metrics_of(signals, bounds=None):
    ideal = ideal_motion(signals["fe"], CRAFT, 1e-3, signals["attitude"][0], signals["p_true"][0])
    return compute_metrics(signals, CRAFT, ideal, bounds), ideal


def test_emulation_errors_of_the_ideal_spacecraft_itself_are_zero_and_scale():
    signals = synthetic_run()
    _, ideal = metrics_of(signals)
    signals.update(v_true=ideal["v"].copy(), attitude=ideal["R"].copy(), p_true=ideal["p"].copy())
    m, _ = metrics_of(signals)
    assert m["emulation_error"] == m["emulation_error_linear"] == m["emulation_error_angular"] == 0
    assert m["attitude_error_end_deg"] == pytest.approx(0, abs=1e-6) and m["position_error_end_m"] == 0
    signals["v_true"] = 0.96 * ideal["v"]
    m, _ = metrics_of(signals)
    for key in ("emulation_error", "emulation_error_linear", "emulation_error_angular"):
        assert m[key] == pytest.approx(0.04, rel=1e-9), key


def test_attitude_and_position_errors_at_the_end():
    signals = synthetic_run()
    _, ideal = metrics_of(signals)
    ramp = np.linspace(0.0, 1.0, len(signals["t"]))  # the errors grow from nothing at the start
    turn = Rotation.from_rotvec(np.outer(ramp, [0.0, 0.0, math.radians(3.0)])).as_matrix()
    signals["attitude"] = (turn @ ideal["R"].reshape(-1, 3, 3)).reshape(-1, 9)
    signals["p_true"] = ideal["p"] + np.outer(ramp, [0.03, -0.04, 0.0])
    m, _ = metrics_of(signals)
    assert m["attitude_error_end_deg"] == pytest.approx(3.0, rel=1e-9)
    assert m["position_error_end_m"] == pytest.approx(0.05, rel=1e-12)
    assert m["position_error_max_m"] == pytest.approx(0.05, rel=1e-12)


def test_tracking_errors_follow_their_definitions():
    signals = synthetic_run()
    signals["w_f"] = 1.1 * signals["qd"]
    signals["w"] = 0.8 * signals["qd"]
    signals["w_true"] = 0.97 * signals["qd"]
    signals["tauI"] = signals["tauId"].copy()
    signals["tauI"][:, 2] += 0.5
    m, _ = metrics_of(signals)
    assert m["velocity_tracking_error"] == pytest.approx(0.1, rel=1e-12)
    assert m["velocity_tracking_error_measured"] == pytest.approx(0.2, rel=1e-12)
    assert m["velocity_tracking_error_true"] == pytest.approx(0.03, rel=1e-12)
    assert all(j["velocity_tracking_error"] == pytest.approx(0.1) for j in m["per_joint"].values())
    tau_d = signals["tauId"]
    assert m["torque_tracking_error"] == pytest.approx(
        0.5 * math.sqrt(len(tau_d)) / np.linalg.norm(tau_d), rel=1e-12
    )
    hold = signals["tauI"][:1]
    dynamic = np.linalg.norm(signals["tauI"] - tau_d) / np.linalg.norm(tau_d - hold)
    assert m["torque_tracking_error_dynamic"] == pytest.approx(dynamic, rel=1e-12)
    assert m["per_joint"]["azimuth"]["torque_tracking_error"] == 0


def test_the_last_minute_is_measured_on_its_own():
    n = 100_001  # 100 s
    signals = synthetic_run(n)
    signals["w_f"] = signals["qd"].copy()
    signals["w_f"][:40_001] *= 1.5  # a bad start, tracked perfectly from 40 s on
    m, _ = metrics_of(signals)
    assert m["last_60_s"]["velocity_tracking_error"] == 0
    assert m["velocity_tracking_error"] == pytest.approx(0.5 * math.sqrt(0.4), rel=0.02)


def test_estimates_at_their_bounds_valves_and_the_joint_limits():
    n = 400
    signals = synthetic_run(n)
    estimates = np.tile([5.0, 1.0], (n, 1))
    estimates[:100, 0] = 10.0  # at its upper bound a quarter of the run
    signals["k_estimates"] = estimates
    signals["u"] = np.zeros((n, 6))
    signals["u"][:, 4] = np.where(np.arange(n) % 40 < 20, 0.5, -0.5)  # 20 reversals in 0.4 s
    signals["q_true"] = np.tile(np.radians([0, 45, -90, 45, 0, 0]), (n, 1))
    signals["q_true"][-1, 2] = np.radians(-136)  # the Elbow 1 deg past its limit
    m, _ = metrics_of(signals, {"k_estimates": (np.array([0.0, -1.0]), np.array([10.0, 2.0]))})
    assert m["estimates"]["k_estimates"]["fraction_at_bound"] == [0.25, 0.0]
    assert m["estimates_at_bound"] == 0.25
    assert (
        m["valve_reversals_per_s"] == pytest.approx(19 / 0.4)
        and m["per_joint"]["yaw"]["valve_reversals_per_s"] > 0
    )
    assert m["joint_limit_margin_deg"] == pytest.approx(-1.0, abs=1e-9)
    assert m["per_joint"]["elbow"]["joint_limit_margin_deg"] == pytest.approx(-1.0, abs=1e-9)
    with pytest.raises(ValueError, match="k_estimates"):
        compute_metrics({k: v for k, v in signals.items() if k != "k_estimates"}, CRAFT, metrics_of(signals)[1],
                        {"k_estimates": (np.zeros(2), np.ones(2))})  # fmt: skip


def test_every_figure_has_a_definition():
    m, _ = metrics_of(synthetic_run())
    figures = {k for k, v in m.items() if isinstance(v, float)}
    assert figures <= set(DEFINITIONS), figures - set(DEFINITIONS)
    assert set(m["last_60_s"]) <= set(DEFINITIONS)


def test_the_estimates_and_their_bounds_are_found_in_the_closed_loop():
    diag = Diagnostics()
    graph = flatten(experiment_diagram("impulsive"), diag)
    found = find_estimates(graph)
    assert set(found.sources) == {"velocity_estimates", "torque_estimates"}
    assert len(found.sources["velocity_estimates"]) == 24 and len(found.sources["torque_estimates"]) == 18
    assert found.sources["velocity_estimates"][3] == "master.joints.azimuth.velocity_loop.estimates[4]"
    values = {name: ep.value for name, ep in graph.params.items()}
    bounds = found.evaluate(values)
    lo, hi = bounds["velocity_estimates"]
    elbow = {
        k: float(values[f"master.joints.elbow.{k}"])
        for k in ("m0", "c0", "Fc0", "g0", "box", "Fc_max", "g_max")
    }
    box = elbow["box"]  # the Elbow's [m, c, Fc, g]: boxes around the initial estimates
    expected = [
        elbow["m0"] / box,
        elbow["c0"] / box,
        elbow["Fc0"] - elbow["Fc_max"],
        elbow["g0"] - elbow["g_max"],
    ]
    assert lo[8:12].tolist() == pytest.approx(expected)
    assert hi[8].item() == pytest.approx(elbow["m0"] * box)
    lo_t, hi_t = bounds["torque_estimates"]
    azimuth = {k: float(values[f"master.joints.azimuth.{k}"]) for k in ("Q0", "L0", "box")}
    assert lo_t[0] == pytest.approx(azimuth["Q0"] / azimuth["box"])
    assert hi_t[2] == pytest.approx(azimuth["L0"] * azimuth["box"])
    values["master.joints.elbow.g_max"] = np.asarray(123.0)
    assert found.evaluate(values)["velocity_estimates"][0][11] == elbow["g0"] - 123.0


def test_the_noise_drift_floor_in_a_closed_form_and_against_drawn_noise_on_the_ideal_spacecraft():
    """A white wrench noise integrated while pushed: the RMS drift at the end in closed form for
    one pushed window at a fixed attitude; then noise drawn at the sensor, moved to the centre of
    mass as the Master does ([R f; R (n - c x f)], rigidbody.wrench_sensor_to_com), masked per
    world component and integrated by the ideal spacecraft (ideal.py's own dynamics) on a
    spinning body: the position's RMS over 400 draws for a spin about an oblique axis (the
    attitude's sign convention matters there: R^T instead of R gives another floor), the
    attitude's for a spin about the symmetry axis (torque-free drift, first-order exact)."""
    h, n = 1e-3, 600
    pushed = np.zeros((n, 6))
    pushed[100:300, 1] = 1  # y force, 0.2 s
    eye = np.tile(np.eye(3).reshape(1, 9), (n, 1))
    cov = mt.wrench_noise_covariance([0.2] * 3 + [0.02] * 3, [0, 0, 0])
    position, attitude = mt.noise_drift_floor(pushed, eye, cov, h, CRAFT.mass, CRAFT.inertia)
    drift = h * (n - 1 - np.arange(100, 300)) * h  # h (T - t_k)
    assert position == pytest.approx(0.2 * np.sqrt(np.sum(drift**2)) / CRAFT.mass, rel=1e-12)
    assert attitude == 0
    rng = np.random.default_rng(7)
    pushed = (rng.random((n, 6)) < 0.4).astype(float)
    pushed[0] = 0
    sigma, c = np.array([0.2, 0.3, 0.1, 0.02, 0.03, 0.01]), np.array([0.01, -0.02, 0.25])
    cov = mt.wrench_noise_covariance(sigma, c)

    def drawn(spin, pushed, sigma, draws=400):
        clean = ideal_motion(spin, CRAFT, h)
        R = clean["R"].reshape(n, 3, 3)
        p_err, a_err = [], []
        for _ in range(draws):
            ns = rng.standard_normal((n, 6)) * sigma
            f = np.einsum("kij,kj->ki", R, ns[:, :3])
            m = np.einsum("kij,kj->ki", R, ns[:, 3:] - np.cross(c, ns[:, :3]))
            noisy = ideal_motion(spin + np.hstack([f, m]) * pushed, CRAFT, h)
            p_err.append(np.linalg.norm(noisy["p"][-1] - clean["p"][-1]))
            a_err.append(mt.rotation_angle(noisy["R"][-1:], clean["R"][-1:])[0])
        rms = np.sqrt(np.mean(np.square(p_err))), np.degrees(np.sqrt(np.mean(np.square(a_err))))
        return clean["R"], rms

    oblique = np.zeros((n, 6))
    oblique[0, 3:] = np.array([10.0, -4.0, 3.0]) / h  # a kick: about 2.5 rad/s about an oblique axis
    x_only = np.zeros((n, 6))
    x_only[50:550, 0] = 1  # the world x force only: which axes of the sensor it sees depends on R
    lopsided = np.array([0.02, 0.4, 0.02, 0.02, 0.03, 0.01])  # mostly the sensor's y force
    R, (p_rms, _) = drawn(oblique, x_only, lopsided)
    lopsided_cov = mt.wrench_noise_covariance(lopsided, c)
    position, _ = mt.noise_drift_floor(x_only, R, lopsided_cov, h, CRAFT.mass, CRAFT.inertia)
    assert position == pytest.approx(p_rms, rel=0.08)
    transposed = R.reshape(n, 3, 3).transpose(0, 2, 1).reshape(n, 9)
    wrong, _ = mt.noise_drift_floor(x_only, transposed, lopsided_cov, h, CRAFT.mass, CRAFT.inertia)
    assert abs(wrong / position - 1) > 0.3
    about_z = np.zeros((n, 6))
    about_z[0, 5] = CRAFT.inertia[2, 2] * 3.0 / h  # 3 rad/s about the symmetry axis: 1.8 rad in 0.6 s
    R, (_, a_rms) = drawn(about_z, pushed, sigma)
    _, attitude = mt.noise_drift_floor(pushed, R, cov, h, CRAFT.mass, CRAFT.inertia)
    assert attitude == pytest.approx(a_rms, rel=0.08)
    # at rest at an oblique attitude, one world moment component, uneven moment noise: the
    # attitude's convention and the inertia in world axes matter here
    R0 = Rotation.from_rotvec([0.9, -0.6, 0.4]).as_matrix()
    z_moment = np.zeros((n, 6))
    z_moment[50:550, 5] = 1
    uneven = np.array([0.2, 0.2, 0.2, 0.04, 0.005, 0.01])
    clean = ideal_motion(np.zeros((n, 6)), CRAFT, h, R0)
    R = clean["R"].reshape(n, 3, 3)
    errors = []
    for _ in range(300):
        ns = rng.standard_normal((n, 6)) * uneven
        m = np.einsum("kij,kj->ki", R, ns[:, 3:] - np.cross(c, ns[:, :3]))
        noisy = ideal_motion(np.hstack([np.zeros((n, 3)), m]) * z_moment, CRAFT, h, R0)
        errors.append(mt.rotation_angle(noisy["R"][-1:], clean["R"][-1:])[0])
    drawn_rms = np.degrees(np.sqrt(np.mean(np.square(errors))))
    uneven_cov = mt.wrench_noise_covariance(uneven, c)
    _, attitude = mt.noise_drift_floor(z_moment, clean["R"], uneven_cov, h, CRAFT.mass, CRAFT.inertia)
    assert attitude == pytest.approx(drawn_rms, rel=0.08)
    transposed = R.transpose(0, 2, 1).reshape(n, 9)
    _, wrong = mt.noise_drift_floor(z_moment, transposed, uneven_cov, h, CRAFT.mass, CRAFT.inertia)
    assert abs(wrong / attitude - 1) > 0.1


def test_the_run_reports_the_drift_floor_unless_the_workspace_guard_stopped_it():
    signals = synthetic_run()
    signals["pushed"] = (signals["pushed"] > 0).astype(float)
    signals["guard_mode"] = np.zeros((len(signals["t"]), 1))
    cov = mt.wrench_noise_covariance([0.2] * 3 + [0.02] * 3, [0, 0, 0.25])
    ideal = ideal_motion(signals["fe"], CRAFT, 1e-3, signals["attitude"][0], signals["p_true"][0])
    m = compute_metrics(signals, CRAFT, ideal, None, cov)
    expected = mt.noise_drift_floor(
        signals["pushed"], signals["attitude"], cov, 1e-3, CRAFT.mass, CRAFT.inertia
    )
    assert (m["position_error_floor_m"], m["attitude_error_floor_deg"]) == expected and expected[0] > 0
    signals["guard_mode"][300] = 2  # the guard held the prototype for a step: no drift to the end
    m = compute_metrics(signals, CRAFT, ideal, None, cov)
    assert m["position_error_floor_m"] is None and m["attitude_error_floor_deg"] is None
    assert compute_metrics(signals, CRAFT, ideal)["position_error_floor_m"] is None  # no noise given
