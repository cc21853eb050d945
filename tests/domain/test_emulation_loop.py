"""The domain blocks composed as Master + plant + ideal spacecraft (tests/domain/emulation.py):
they connect, the loop is stable and the prototype follows the emulated spacecraft. The
experiments (issue 4, item 4) measure and tune this properly; the bounds here are loose."""

import casadi as ca
import numpy as np

from .emulation import emulation_loop, metrics


def pulses(t):
    """Two 0.2 s thruster-like pulses, the second cancelling the first (seed Fig. 2.1, smaller)."""
    on = lambda a, b: ca.if_else(ca.logic_and(t >= a, t < b), 1, 0)  # noqa: E731
    return ca.vertcat(20, -15, 10, 2, -2, 1.5) * (on(0.5, 0.7) - on(3.0, 3.2))


def test_master_and_plant_close_the_loop_and_emulate_the_spacecraft():
    out = emulation_loop(pulses, imperfect=True).run(5000)
    m = metrics(out)
    print("\n" + ", ".join(f"{k} {100 * v:.1f} %" for k, v in m.items()))
    assert all(np.all(np.isfinite(v)) for v in out.values())
    assert m["velocity_tracking_error"] < 0.2
    assert m["torque_tracking_error"] < 0.05
    assert m["generator_vs_ideal"] < 0.05
    assert m["emulation_error"] < 0.35
    coasting = out["ideal.v"][1000:2900]  # between the pulses the spacecraft drifts at constant v
    assert np.abs(coasting[:, :3] - coasting[0, :3]).max() < 1e-9
    assert np.abs(out["plant.v"][1500:2900] - out["ideal.v"][1500:2900]).max() < 0.05
