"""The whole emulation as one loop of domain blocks (Master + plant), wired by hand: what
diagrams/master.yaml and plant.yaml will say, for the domain tests until those diagrams exist.

Master: kinematics -> gravity compensation (1.4) -> trajectory generator (1.3) -> damped inverse
-> six joint controllers (1.8)-(1.9), with the manipulator + payload gravity model as feed-forward.
Plant: TitanPlant under the external wrench fe, optionally seen through the sensor models.
Reference: FreeFloatingSpacecraft (1.1) under the same fe.
"""

from __future__ import annotations

import math

import numpy as np

from zerog_fmu.blocks.continuous import FilteredDerivative
from zerog_fmu.blocks.domain.gravity import ManipulatorGravity, PrototypeGravity
from zerog_fmu.blocks.domain.hydraulics import (
    TITAN_COULOMB,
    TITAN_LEAKAGE,
    TITAN_VALVE_GAIN,
    TITAN_VELOCITY_GAIN,
    TITAN_VISCOUS,
    TitanPlant,
)
from zerog_fmu.blocks.domain.joint_control import AdaptiveTorqueLoop, AdaptiveVelocityLoop
from zerog_fmu.blocks.domain.kinematics import (
    TITAN_HOME,
    DampedInverse,
    JointTorqueFromWrench,
    TitanKinematics,
)
from zerog_fmu.blocks.domain.sensors import ForceSensor, JumpFilter, RateSensor, Resolver
from zerog_fmu.blocks.domain.spacecraft import FreeFloatingSpacecraft, TrajectoryGenerator
from zerog_fmu.compiler.blocksim import simulate_block

from .loop import Loop

H = 1e-3


def joint_scales(plant: TitanPlant) -> tuple[np.ndarray, np.ndarray]:
    """Effective inertia of each joint at the home pose (links + prototype), and its ratio to the
    20 kg m^2 joint the controller defaults are tuned for: the per-joint gain scale."""
    kin = simulate_block(TitanKinematics(), 1, H, {"q": TITAN_HOME})
    R, J = kin["R"][0].reshape(3, 3), kin["J"][0].reshape(6, 6)
    Mp = np.zeros((6, 6))
    Mp[:3, :3], Mp[3:, 3:] = float(plant.p["mp"]) * np.eye(3), R @ plant.p["Ip"] @ R.T
    m_eff = np.diag(np.diag(plant.p["m_joint"]) + J.T @ Mp @ J)
    return m_eff, m_eff / 20.0


def emulation_loop(
    fe, imperfect: bool = False, compensate: float = 0.0, payload_feedforward: bool = True
) -> Loop:
    plant = TitanPlant()
    R0 = simulate_block(TitanKinematics(), 1, H, {"q": TITAN_HOME})["R"][0].reshape(3, 3)
    m_eff, s = joint_scales(plant)
    f0 = ForceSensor().p["f0"] if imperfect else np.zeros(6)
    blocks = {
        "plant": plant,
        "kin": TitanKinematics(),
        "grav": PrototypeGravity(f0=f0),
        "gen": TrajectoryGenerator(R0=R0),
        "inv": DampedInverse(),
        "jt": JointTorqueFromWrench(),
        "mg": ManipulatorGravity(payload_mass=9.0 if payload_feedforward else 0.0),
        "wdd": FilteredDerivative(width=6, a=3 * math.pi),
        "ideal": FreeFloatingSpacecraft(R0=R0),
    }
    wires = {
        "plant.fe": fe,
        "ideal.fe": fe,
        "grav.R": "kin.R",
        "gen.wrench": "grav.fe_est",
        "inv.J": "kin.J",
        "inv.v": "gen.v",
        "jt.J": "kin.J",
        "jt.w": "grav.fs_com",
        "wdd.u": "inv.qd",
    }
    if imperfect:
        blocks.update(
            resolver=Resolver(),
            rate=RateSensor(seed=1),
            jr3=ForceSensor(seed=2),
            rate_filter=JumpFilter(rate=20.0, a=2 * math.pi * 20),
        )
        wires.update(
            {
                "resolver.q": "plant.q",
                "rate.w": "plant.w",
                "rate_filter.u": "rate.w_meas",
                "jr3.fs": "plant.fs",
            }
        )
        q, w, fs = "resolver.q_meas", "rate_filter.y", "jr3.fs_meas"
    else:
        q, w, fs = "plant.q", "plant.w", "plant.fs"
    wires.update({"kin.q": q, "mg.q": q, "grav.fs": fs})
    for i in range(6):
        blocks[f"vel{i}"] = AdaptiveVelocityLoop(
            K1_min=400 * s[i],
            K1_max=800 * s[i],
            lm=500 * s[i],
            lc=5000 * s[i],
            lF=2e4 * s[i],
            lg=2e4 * s[i],
            theta0=0.8 * np.array([m_eff[i], TITAN_VISCOUS[i], TITAN_COULOMB[i], 0.0]),
        )
        blocks[f"der{i}"] = FilteredDerivative(a=3 * math.pi)
        blocks[f"tq{i}"] = AdaptiveTorqueLoop(
            lQ=5e3 * TITAN_VALVE_GAIN[i] / 6.4e4,
            lP=3e3 * TITAN_VELOCITY_GAIN[i] / 5.7e4,
            theta0=0.8 * np.array([TITAN_VALVE_GAIN[i], TITAN_VELOCITY_GAIN[i], TITAN_LEAKAGE[i]]),
        )
        wires.update(
            {
                f"vel{i}.wd": f"inv.qd[{i + 1}]",
                f"vel{i}.wd_dot": f"wdd.y[{i + 1}]",
                f"vel{i}.w": f"{w}[{i + 1}]",
                f"vel{i}.tau_ext": f"jt.tau[{i + 1}]",
                f"vel{i}.tau_g": f"mg.tau_g[{i + 1}]",
                f"vel{i}.enable": 1.0,
                f"vel{i}.adapt": 1.0,
                f"vel{i}.compensate": compensate,
                f"vel{i}.rest": 0.0,
                f"der{i}.u": f"vel{i}.tauId",
                f"tq{i}.tauId": f"vel{i}.tauId",
                f"tq{i}.tauId_dot": f"der{i}.y",
                f"tq{i}.tauI": f"plant.tauI[{i + 1}]",
                f"tq{i}.w": f"{w}[{i + 1}]",
                f"tq{i}.enable": 1.0,
                f"tq{i}.adapt": 1.0,
            }
        )
    wires["plant.u"] = [f"tq{i}.u" for i in range(6)]
    logs = ["plant.v", "gen.v", "ideal.v", "inv.qd", "plant.w", "plant.tauI"] + [
        f"vel{i}.tauId" for i in range(6)
    ]
    return Loop(H, blocks, wires, logs)


def metrics(out: dict[str, np.ndarray]) -> dict[str, float]:
    """Provisional figures (the experiments command will fix the definitions): relative 2-norm
    errors over the whole run, stacked over joints (or the six twist components)."""
    qd, w = out["inv.qd"], out["plant.w"]
    tau_d = np.column_stack([out[f"vel{i}.tauId"][:, 0] for i in range(6)])
    rel = lambda a, b: float(np.linalg.norm(a - b) / np.linalg.norm(b))  # noqa: E731
    return {
        "velocity_tracking_error": rel(w, qd),
        "torque_tracking_error": rel(out["plant.tauI"], tau_d),
        "emulation_error": rel(out["plant.v"], out["ideal.v"]),
        "generator_vs_ideal": rel(out["gen.v"], out["ideal.v"]),
    }
