"""The seed's emulation experiments (ch. 2): run the closed loop, measure it, draw its figures.

``run_experiment("impulsive", out)`` does what the lab did:

1. calibrate: identify the prototype's mass, centre of mass and JR3 offsets from static poses of
   the simulated plant, with the seed's residuals in the readings (seed 1.4,
   ``zerog_fmu.lab.static_poses``), and give them to the Master;
2. run Master + plant under the scenario's force-moments (``diagrams/experiments/<name>.yaml``);
3. integrate the ideal free-floating spacecraft (1.1) under the same wrench (``ideal``);
4. write ``metrics.json`` (``scorecard``) and the figures (``figures``).

Two backends return the same signals (``scorecard.SIGNALS`` and the estimate signals), so the
metrics and figures do not care which one ran: ``runtime`` co-simulates the compiled Master and
robot FMUs on ``zerog_fmu.runtime`` (``experiment_runtime``), by default cross-checked against
``reference``, the Python evaluation of the closed-loop diagram (``zerog_fmu.compiler.simulate``).

For many runs (sweeps, Monte-Carlo, a campaign on Dask) the work splits in two:
``prepare_experiment`` compiles the closed loop and builds the FMUs once (a picklable ``Setup``);
``run_prepared(setup, out_dir, duration, params)`` runs one case with its own parameter values
(start values, by closed-loop name: ``master.joints.elbow.K1_min``, ``plant.noise_seed``,
``scenario.force``) in its own folder and returns the metrics dict. It keeps no global state;
``fast=True`` is the cheap kind of run: no reference cross-check, no runtime recording files.
"""

from __future__ import annotations

import difflib
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from zerog_fmu.lab.estimates import EstimateBounds
from zerog_fmu.lab.scorecard import GOALS, SEED, SIGNALS

SCENARIOS = ("impulsive", "smooth")
BACKENDS = ("runtime", "reference")
DEFAULT_DURATION = 60.0  # s: the scenarios' plans end at 56 s (pulses) / 58 s (smooth pushes)
IDENTIFICATION_POSES = 48  # the calibration's static poses (about a minute of the lab's time)


class ExperimentError(ValueError):
    """A bad experiment request (unknown scenario or parameter, bad duration, a failed run)."""


def experiment_diagram(scenario: str) -> Path:
    """The shipped closed-loop diagram of a scenario."""
    if scenario not in SCENARIOS:
        raise ExperimentError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    return diagrams_folder() / "experiments" / f"{scenario}.yaml"


def diagrams_folder() -> Path:
    """Where the shipped diagrams are installed (the package ``zerog_fmu.diagrams``)."""
    import importlib

    return Path(str(importlib.import_module("zerog_fmu.diagrams").__file__)).resolve().parent


@dataclass
class Setup:
    """What every run of a scenario shares: built once by ``prepare_experiment``, picklable (the
    compiled model, kept for the reference backend and the cross-check, is not pickled)."""

    scenario: str
    step: float
    defaults: dict[str, np.ndarray]  # every parameter of the closed loop, by its name
    structural: list[str]  # fixed when compiled (their values are in defaults): not settable per run
    start: dict[str, Any]  # values every run starts with (non-structural overrides)
    overrides: dict[str, Any]  # what the setup was compiled with
    estimates: EstimateBounds
    fmus: dict[str, Path] = field(default_factory=dict)  # runtime backend: the built FMUs
    model: Any = None

    def __getstate__(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "model"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, model=None)

    def values(self, params: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
        """Every parameter's value: the defaults, then ``start``, then ``params`` (checked)."""
        values = dict(self.defaults)
        for name, value in {**self.start, **dict(params or {})}.items():
            if name in self.structural:
                raise ExperimentError(
                    f"parameter {name} is structural: it is fixed when the model is compiled "
                    "(give it to prepare_experiment's overrides, or --set it)"
                )
            if name not in self.defaults:
                hint = difflib.get_close_matches(name, list(self.defaults), 1)
                raise ExperimentError(
                    f"unknown parameter {name!r}" + (f"; did you mean {hint[0]!r}?" if hint else "")
                )
            arr = np.asarray(value, float)
            if arr.size != self.defaults[name].size:
                raise ExperimentError(
                    f"parameter {name} takes {self.defaults[name].size} value(s), got {arr.size}"
                )
            values[name] = arr.reshape(self.defaults[name].shape)
        return values


def prepare_experiment(
    scenario: str,
    folder: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    backend: str = "runtime",
    progress: bool = False,
) -> Setup:
    """Compile a scenario's closed loop (with ``overrides`` by name, as ``--set`` does) and, for
    the runtime backend, build its FMUs into ``folder``. Overrides of structural parameters go
    into the FMUs; the others become the runs' start values (the FMUs stay the cached ones)."""
    from zerog_fmu.compiler.assemble import assemble
    from zerog_fmu.compiler.flatten import flatten
    from zerog_fmu.core.diagnostics import Diagnostics
    from zerog_fmu.lab.estimates import find_estimates

    if backend not in BACKENDS:
        raise ExperimentError(f"unknown backend {backend!r}; available: {', '.join(BACKENDS)}")
    overrides = dict(overrides or {})
    diag = Diagnostics()
    graph = flatten(experiment_diagram(scenario), diag, overrides)
    model = assemble(graph, diag) if graph is not None and not diag.errors else None
    diag.raise_if_errors()
    assert graph is not None and model is not None
    structural = set(model.baked_parameters)
    defaults = {name: np.asarray(ep.value, float) for name, ep in graph.params.items() if name in structural}
    defaults.update({v.name: np.asarray(v.start, float) for v in model.parameters})
    setup = Setup(
        scenario=scenario,
        step=model.step,
        defaults=defaults,
        structural=sorted(structural),
        start={k: defaults[k] for k in overrides if k not in structural},  # evaluated, as compiled
        overrides=overrides,
        estimates=find_estimates(graph),
        model=model,
    )
    if backend == "runtime":
        build_setup_fmus(setup, folder, progress)
    return setup


def build_setup_fmus(setup: Setup, folder: str | Path | None = None, progress: bool = False) -> None:
    """Build the setup's Master and robot FMUs into ``folder`` (default out/<scenario>/runtime)."""
    from zerog_fmu.lab.experiment_runtime import build_fmus

    built = {k: v for k, v in setup.overrides.items() if k in setup.structural}
    where = Path(folder) if folder is not None else Path("out") / setup.scenario / "runtime"
    setup.fmus = build_fmus(setup.scenario, built, where.resolve(), progress)


def jr3_noise_covariance(values: Mapping[str, np.ndarray]) -> np.ndarray:
    """The simulated JR3's white noise (``plant.jr3_noise`` scaled by ``plant.imperfections``) as
    a covariance in sensor axes at the centre of mass where the Master moves the sensed wrench
    (``master.prototype_com``, the calibrated one): for the drift floors."""
    from zerog_fmu.lab.metrics import wrench_noise_covariance

    sigma = np.asarray(values["plant.jr3_noise"], float) * float(values["plant.imperfections"])
    return wrench_noise_covariance(sigma, values["master.prototype_com"])


def calibration(values: Mapping[str, np.ndarray], poses: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """The payload calibration (seed 1.4, ``static_poses.calibrate``) on the simulated plant, whose
    true payload, JR3 offsets and noise are the plant's parameters, the residuals scaled by
    ``plant.imperfections`` and drawn from ``plant.noise_seed``. Done twice on the same designed
    poses: with the seed's residuals (the identification figures), and with only those the
    simulated plant has too (slight motion while reading, JR3 noise): the Master gets the latter,
    since its JR3 has no cable, calibration error or kinematic error that an offset could absorb.
    Returns (the Master's parameters, the report)."""
    from zerog_fmu.lab.static_poses import Payload, PoseSimulator, Residuals, calibrate, design_poses

    scale = float(values["plant.imperfections"])
    truth = Payload(
        m=float(values["plant.prototype_mass"]),
        c=np.asarray(values["plant.prototype_com"], float),
        f0=np.asarray(values["plant.jr3_offsets"], float) * scale,
        sigma=np.asarray(values["plant.jr3_noise"], float) * scale,
    )
    seed = int(values["plant.noise_seed"])
    q = design_poses(poses)
    realistic = calibrate(PoseSimulator(truth, Residuals().scaled(scale), seed=seed), q)
    used = calibrate(
        PoseSimulator(truth, Residuals().scaled(scale).motion_only(), seed=seed), q, validation=0
    )
    found = used.found
    report = realistic.found.as_dict()
    report.update(
        prediction_error=realistic.prediction_error,
        reread_poses=[i + 1 for i in realistic.reread],
        master={
            **found.parameters(),
            "relative_error": found.relative_error,
            "payload_error": {
                "m_kg": found.m - truth.m,
                "c_m": (found.c - truth.c).tolist(),
                "f0": (found.f0 - truth.f0).tolist(),
            },
            "residuals": "slight motion while reading and JR3 noise (what the simulated plant has)",
        },
    )
    return found.parameters(), report


def run_reference(
    model: Any, duration: float, params: Mapping[str, Any], progress: bool
) -> dict[str, np.ndarray]:
    """The Python reference simulation of the compiled closed loop: signals by name, plus "t"."""
    from zerog_fmu.compiler.simulate import simulate_model

    result = simulate_model(model, duration, params=params, progress=progress)
    return {"t": result.time, **{k: v.reshape(len(result.time), -1) for k, v in result.outputs.items()}}


def cross_check(signals: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """How far the runtime's signals are from the reference's, sample for sample (common length)."""
    n = min(len(signals["t"]), len(reference["t"]))
    worst: dict[str, float] = {}
    for name in signals:
        if name == "t":
            continue
        a, b = np.asarray(signals[name])[:n], np.asarray(reference[name])[:n]
        scale = max(float(np.max(np.abs(b))), 1e-300)
        worst[name] = float(np.max(np.abs(a - b))) / scale
    return {"samples": n, "max_relative_difference": max(worst.values()), "per_signal": worst}


def _timer() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(t0: tuple[float, float]) -> dict[str, float]:
    return {"wall_s": time.perf_counter() - t0[0], "cpu_s": time.process_time() - t0[1]}


def run_prepared(
    setup: Setup,
    out_dir: str | Path,
    duration: float = DEFAULT_DURATION,
    params: Mapping[str, Any] | None = None,
    backend: str | None = None,
    fast: bool = False,
    identify_poses: int = IDENTIFICATION_POSES,
    figures: bool = True,
    progress: bool = False,
    signals: Sequence[str] = (),
) -> dict[str, Any]:
    """One run of a prepared scenario in ``out_dir`` with the parameter values ``params``; writes
    ``metrics.json`` (and the figures) there and returns the same dict.

    ``backend``: "runtime" when the setup has FMUs, else "reference". ``fast``: no cross-check
    against the reference and no runtime recording (the metrics and figures are the same).
    ``identify_poses`` 0, or ``params`` naming the Master's payload parameters (a parameter file
    from ``zerog identify``), skips the calibration. ``signals``: outputs of the closed-loop
    diagram to capture as well (on the runtime: the Master's output of that name unless
    ``SOURCES`` says otherwise); the returned dict then holds ``"signals"``, these and the
    metrics' own signals by name with ``"t"``, one row per step (not written to metrics.json)."""
    from zerog_fmu.lab.figures import write_figures
    from zerog_fmu.lab.ideal import ideal_motion, spacecraft_of
    from zerog_fmu.lab.identify import MASTER_PARAMETERS
    from zerog_fmu.lab.scorecard import DEFINITIONS, compute_metrics

    backend = backend or ("runtime" if setup.fmus else "reference")
    if backend not in BACKENDS:
        raise ExperimentError(f"unknown backend {backend!r}; available: {', '.join(BACKENDS)}")
    if backend == "runtime" and not setup.fmus:
        raise ExperimentError("this setup has no FMUs: prepare it with backend='runtime'")
    if not (np.isfinite(duration) and duration > 0):
        raise ExperimentError(f"duration must be a positive number of seconds, got {duration!r}")
    if identify_poses < 0:
        raise ExperimentError(f"the number of identification poses must be >= 0, got {identify_poses}")
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    started = _timer()
    timing: dict[str, Any] = {}
    given = dict(params or {})
    values = setup.values(given)
    run_params = {**setup.start, **given}
    identification = None
    if identify_poses and not set(MASTER_PARAMETERS.values()) & set(given):
        t0 = _timer()
        payload, identification = calibration(values, identify_poses)
        run_params.update(payload)
        values = setup.values(run_params)
        timing["identification"] = _since(t0)
    steps = round(duration / setup.step) + 1  # the rows t_0 .. t_N, as the reference gives
    wanted = list(dict.fromkeys([*SIGNALS, *setup.estimates.sources, *signals]))
    t0 = _timer()
    summary = None
    if backend == "runtime":
        from zerog_fmu.lab.experiment_runtime import SOURCES, run_runtime

        sources = {name: SOURCES.get(name, ("master", name)) for name in wanted}
        captured, summary = run_runtime(
            setup.fmus, run_params, steps, sources, out / "runtime", record=not fast
        )
    else:
        outputs = {v.name for v in _model(setup).outputs}
        unknown = [name for name in wanted if name not in outputs]
        if unknown:
            raise ExperimentError(f"the {setup.scenario} experiment has no output {', '.join(unknown)}")
        full = run_reference(_model(setup), duration, run_params, progress)
        captured = {name: full[name] for name in ("t", *wanted)}
    timing["simulation"] = _since(t0)
    check = None
    if backend == "runtime" and not fast:
        t0 = _timer()
        check = cross_check(captured, run_reference(_model(setup), duration, run_params, progress))
        timing["cross_check"] = _since(t0)
    t0 = _timer()
    craft = spacecraft_of(values)
    ideal = ideal_motion(captured["fe"], craft, setup.step, captured["attitude"][0], captured["p_true"][0])
    bounds = setup.estimates.evaluate(values)
    result: dict[str, Any] = {
        "scenario": setup.scenario,
        "backend": backend,
        "fast": fast,
        "duration_s": float(captured["t"][-1]),
        "step_s": setup.step,
        **compute_metrics(captured, craft, ideal, bounds, jr3_noise_covariance(values)),
    }
    timing["metrics"] = _since(t0)
    if summary is not None:
        result["runtime"] = {
            k: summary.get(k) for k in ("steps", "ended_by", "final_state", "faults", "exec_us")
        }
    if check is not None:
        result["cross_check"] = check
    if identification is not None:
        result["identification_error"] = identification["relative_error"]
        result["identification_prediction_error"] = identification["prediction_error"]
        result["identification"] = identification
    result.update(
        spacecraft={"mass_kg": craft.mass, "inertia_kg_m2": craft.inertia.tolist()},
        parameters={k: _plain(v) for k, v in run_params.items()},
        overrides={k: str(v) for k, v in setup.overrides.items()},
        seed={**SEED[setup.scenario], "identification_error": SEED["identification_error"]},
        goals=dict(GOALS),
        definitions=DEFINITIONS,
    )
    if figures:
        t0 = _timer()
        result["figures"] = [
            p.name for p in write_figures(captured, ideal, out, setup.scenario, list(bounds))
        ]
        timing["figures"] = _since(t0)
    timing["total"] = _since(started)
    result["timing"] = timing
    (out / "metrics.json").write_text(json.dumps(_jsonable(result), indent=2) + "\n")
    if signals:
        result["signals"] = captured
    return result


def run_experiment(
    scenario: str,
    out_dir: str | Path,
    duration: float = DEFAULT_DURATION,
    backend: str = "reference",
    overrides: Mapping[str, Any] | None = None,
    params: Mapping[str, Any] | None = None,
    identify_poses: int = IDENTIFICATION_POSES,
    figures: bool = True,
    fast: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Prepare a scenario and run it once into ``out_dir`` (FMUs, system file and recording in
    ``out_dir/runtime``); ``overrides`` as ``--set``, ``params`` as a parameter file's values."""
    if not (np.isfinite(duration) and duration > 0):
        raise ExperimentError(f"duration must be a positive number of seconds, got {duration!r}")
    if identify_poses < 0:
        raise ExperimentError(f"the number of identification poses must be >= 0, got {identify_poses}")
    setup = prepare_experiment(scenario, overrides=overrides, backend="reference", progress=progress)
    setup.values(params)  # refuse a bad parameter before anything is built
    if backend == "runtime":
        build_setup_fmus(setup, Path(out_dir) / "runtime", progress)
    return run_prepared(setup, out_dir, duration, params, backend, fast, identify_poses, figures, progress)


def _model(setup: Setup) -> Any:
    """The setup's compiled closed loop (compiled again after unpickling)."""
    if setup.model is None:
        from zerog_fmu.compiler.assemble import compile_diagram

        setup.model = compile_diagram(experiment_diagram(setup.scenario), dict(setup.overrides))
    return setup.model


def _plain(v: Any) -> Any:
    arr = np.asarray(v, float)
    return float(arr) if arr.ndim == 0 else arr.tolist()


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer)):
        x = x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None  # undefined (e.g. a reference signal that is zero throughout): null in JSON
    return x
