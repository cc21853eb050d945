"""The adaptive controller (1.8)-(1.9) in the closed-loop diagram (master.yaml around plant.yaml)
on the nominal plant (ideal sensors): with the friction feed-forward off, so that the Coulomb
friction estimates Fc^ must learn the plant's friction (their projection box widened to let
them, and their leak and dead zone off: the shipped ones suit a residual beside the friction
model; no rest below a desired rate, which would freeze them), the same manoeuvre repeated every
8 s is tracked better each time, and the estimates stay inside their boxes and approach the
plant's values."""

import numpy as np
import pytest

from zerog_fmu.compiler.assemble import compile_diagram
from zerog_fmu.compiler.simulate import simulate_model
from zerog_fmu.lab.experiment import experiment_diagram
from zerog_fmu.lab.metrics import relative_error

JOINTS = ["azimuth", "shoulder", "elbow", "pitch", "yaw", "wrist"]
PERIOD = 8.0

LOOP = """
diagram: repeated_manoeuvre
step: 1 ms
outputs: {{qd: 6, w_true: 6, tauId: 6, tauI: 6, velocity_estimates: 24, torque_estimates: 18}}
blocks:
  push:   {{type: PulseTrain, params: {{amplitude: {a}, period: {T}, pulse_width: 0.2, delay: 0.5, width: 6}}}}
  stop:   {{type: PulseTrain, params: {{amplitude: {b}, period: {T}, pulse_width: 0.2, delay: 2.5, width: 6}}}}
  back:   {{type: PulseTrain, params: {{amplitude: {b}, period: {T}, pulse_width: 0.2, delay: 4.5, width: 6}}}}
  return: {{type: PulseTrain, params: {{amplitude: {a}, period: {T}, pulse_width: 0.2, delay: 6.5, width: 6}}}}
  fe:     {{type: Sum, params: {{signs: "++++", width: 6}}}}
  plant:  {{type: subsystem, diagram: {plant}, params: {{imperfections: 0}}}}
  master: {{type: subsystem, diagram: {master}, params: {{sensor_offsets: [0, 0, 0, 0, 0, 0]}}}}
connections:                  # the monitoring outputs left unconnected are only warnings
  - push.y -> fe.in1
  - stop.y -> fe.in2
  - back.y -> fe.in3
  - return.y -> fe.in4
  - fe.y -> plant.fe
  - plant.q -> master.q
  - plant.w -> master.w
  - plant.tauI -> master.tauI, tauI
  - plant.fs -> master.fs
  - master.u -> plant.u
  - master.qd -> qd
  - master.tauId -> tauId
  - master.velocity_estimates -> velocity_estimates
  - master.torque_estimates -> torque_estimates
  - plant.w_true -> w_true
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = experiment_diagram("impulsive").parent.parent
    path = tmp_path_factory.mktemp("loop") / "loop.yaml"
    push = [30, 60, 45, 2, 3, 2]
    path.write_text(
        LOOP.format(
            a=push,
            b=[-p for p in push],
            T=PERIOD,
            plant=folder / "plant.yaml",
            master=folder / "master.yaml",
        )
    )
    no_friction_model = {f"master.joints.{j}.Fc_ff": 0 for j in JOINTS}
    # Fc^ must learn the whole friction: a box to hold it, and no leak or dead zone holding it back
    learning = {}
    for j in JOINTS:
        learning[f"master.joints.{j}.Fc_max"] = 1000
        learning[f"master.joints.{j}.sigma_velocity"] = "[0.01, 0.01, 0, 0]"
        learning[f"master.joints.{j}.dead_zone_velocity"] = "[0.003, 0.003, 0, 0]"
        learning[f"master.joints.{j}.rest_rate"] = 0  # at rest Fc^ would be frozen, its term left out
    model = compile_diagram(path, {**no_friction_model, **learning})
    return model, simulate_model(model, 4 * PERIOD)


def periods(x, t):
    return [x[(t >= k * PERIOD) & (t < (k + 1) * PERIOD)] for k in range(int(round(t[-1] / PERIOD)))]


def test_repeated_manoeuvre_is_tracked_better_each_time(run):
    _, r = run
    t = r.time
    errors = [relative_error(w, qd) for w, qd in zip(periods(r["w_true"], t), periods(r["qd"], t))]
    torque = [relative_error(a, d) for a, d in zip(periods(r["tauI"], t), periods(r["tauId"], t))]
    print("\nperiod  velocity error  torque error")
    for k, (e, q) in enumerate(zip(errors, torque)):
        print(f"{k}  {100 * e:.2f} %  {100 * q:.3f} %")
    assert errors[-1] < 0.9 * errors[0]
    assert all(b <= a * 1.02 for a, b in zip(errors, errors[1:]))  # no period clearly worse than the last
    assert max(torque) < 0.01


def test_estimates_stay_bounded_and_friction_estimates_approach_the_plant(run):
    model, r = run
    t = r.time
    velocity = r["velocity_estimates"].reshape(len(t), 6, 4)
    torque = r["torque_estimates"].reshape(len(t), 6, 3)
    assert np.all(np.isfinite(velocity)) and np.all(np.isfinite(torque))
    params = {
        v.name: np.asarray(v.start, float) for v in model.parameters if v.name.startswith("master.joints.")
    }
    for i, j in enumerate(JOINTS):
        p = lambda name, j=j: params[f"master.joints.{j}.{name}"]  # noqa: E731
        m, c, Fc, g = velocity[:, i].T
        box = p("box")  # the projection box [x0 / box, x0 box]
        assert np.all((m >= p("m0") / box) & (m <= p("m0") * box))
        assert np.all((c >= p("c0") / box) & (c <= p("c0") * box))
        assert np.all(np.abs(g - p("g0")) <= p("g_max")) and np.all(np.abs(Fc - p("Fc0")) <= p("Fc_max"))
        for k, name in enumerate(("Q0", "P0", "L0")):
            x = torque[:, i, k]
            assert np.all((x >= p(name) / box) & (x <= p(name) * box))
            assert np.abs(x[-1] / p(name) - 1) < 0.1  # the sigma-modification keeps it near its prior
    # Fc^ starts at 0 and, with no friction model, learns the Coulomb friction: by the last
    # period it is within 25 % of the plant's, and closer than in the first period (20 % before
    # the velocity gain at rest was cut to a third: the stops now leave less of the friction in
    # the velocity error the law learns from).
    plant_Fc = next(np.asarray(v.start) for v in model.parameters if v.name == "plant.friction_coulomb")
    first, *_, last = [np.max(p_[:, :, 2], axis=0) for p_ in periods(velocity, t)]
    print(
        "Fc^ / Fc of the plant, first and last period:",
        np.round(first / plant_Fc, 3),
        np.round(last / plant_Fc, 3),
    )
    assert np.all(np.abs(last / plant_Fc - 1) < 0.25)
    assert np.all(np.abs(last - plant_Fc) < np.abs(first - plant_Fc))
