"""Benchmark of the FMU export (run by hand: ``python tests/bench/bench_fmu.py``).

Prints, per model (the test models, the six-joint controller stand-in of seed (1.8)-(1.9), and
every shipped diagram that compiles): cold and cached build times, the C cost of one step
measured in C (a small harness compiled here that dlopens the FMU's binary: set inputs, get
outputs, doStep; the best of five blocks of steps, so that other processes on the machine do
not count; also doStep alone, and get, set, doStep, the runtime's order for an FMU without
feed-through), and two peers measured in the same run: the same step evaluated by CasADi from
Python, and the FMU stepped from Python through fmpy. Budgets: the six-joint master step under
10 us (the real-time step is 1 ms); the plant's step under 8 us (issue 13).

``--only plant`` measures the models whose label contains "plant".
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.fmu.fmu_harness import unpack  # noqa: E402
from tests.fmu.fmu_models import MODELS, write_master6  # noqa: E402

HARNESS = r"""
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e; (void)n; (void)c;
    if (s >= fmi2Error) fprintf(stderr, "%s\n", m);
}

static double clock_s(clockid_t id) {
    struct timespec ts;
    clock_gettime(id, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
static double now(void) { return clock_s(CLOCK_MONOTONIC); }
static double cpu(void) { return clock_s(CLOCK_THREAD_CPUTIME_ID); }

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) return 2
/* argv: library guid h steps nu ny vr... (nu input vrs, then ny output vrs) */
int main(int argc, char **argv) {
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    const char *guid = argv[2];
    double h = atof(argv[3]);
    long steps = atol(argv[4]), k;
    int nu = atoi(argv[5]), ny = atoi(argv[6]), i;
    fmi2ValueReference vr_u[512], vr_y[512];
    double u[512], y[512], t0, c0, t, full = 1e300, bare = 1e300, full_cpu = 1e300, late = 1e300;
    int block;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c;
    if (!lib || argc < 7 + nu + ny) return 1;
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2GetReal); LOAD(fmi2DoStep);
    LOAD(fmi2FreeInstance);
    for (i = 0; i < nu; ++i) vr_u[i] = (fmi2ValueReference)atol(argv[7 + i]);
    for (i = 0; i < ny; ++i) vr_y[i] = (fmi2ValueReference)atol(argv[7 + nu + i]);
    c = fmi2Instantiate("bench", fmi2CoSimulation, guid, "", &cb, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, 0, 0, 0, 0, 0) || fmi2EnterInitializationMode(c) ||
        fmi2ExitInitializationMode(c)) return 3;
    for (i = 0; i < nu; ++i) u[i] = 1e-3 * (i + 1);
    /* five blocks each of steps/5 full steps (set, get, doStep), then of bare doSteps; the best block */
    for (block = 0, k = 0; block < 5; ++block) {
        long end = k + steps / 5;
        t0 = now();
        c0 = cpu();
        for (; k < end; ++k) {
            u[k % (nu ? nu : 1)] += nu ? 1e-9 : 0;
            if ((nu && fmi2SetReal(c, vr_u, nu, u)) || fmi2GetReal(c, vr_y, ny, y) || fmi2DoStep(c, k * h, h, 1))
                return 4;
        }
        t = (now() - t0) / (steps / 5);
        if (t < full) full = t;
        t = (cpu() - c0) / (steps / 5);
        if (t < full_cpu) full_cpu = t;
    }
    for (block = 0; block < 5; ++block) {
        long end = k + steps / 5;
        t0 = now();
        for (; k < end; ++k)
            if (fmi2DoStep(c, k * h, h, 1)) return 5;
        t = (now() - t0) / (steps / 5);
        if (t < bare) bare = t;
    }
    /* the runtime's order for an FMU without feed-through: get outputs, set inputs, doStep */
    for (block = 0; block < 5; ++block) {
        long end = k + steps / 5;
        t0 = now();
        for (; k < end; ++k) {
            u[k % (nu ? nu : 1)] += nu ? 1e-9 : 0;
            if (fmi2GetReal(c, vr_y, ny, y) || (nu && fmi2SetReal(c, vr_u, nu, u)) || fmi2DoStep(c, k * h, h, 1))
                return 6;
        }
        t = (now() - t0) / (steps / 5);
        if (t < late) late = t;
    }
    fmi2FreeInstance(c);
    printf("%.6e %.6e %.6e %.6e %.17g\n", full, bare, full_cpu, late, y[0]);
    return 0;
}
"""


def compile_harness(work: Path) -> Path:
    import fmpy

    src = work / "harness.c"
    src.write_text(HARNESS)
    exe = work / "harness"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-O2", "-I", str(headers), "-o", str(exe), str(src), "-ldl", "-lm"], check=True)
    return exe


def c_step_cost(exe: Path, fmu: Path, model, work: Path, steps: int) -> tuple[float, float, float, float]:
    """(set, get, doStep; doStep alone; the first's CPU time; get, set, doStep) per step [s]."""
    from fmpy import read_model_description

    folder = unpack(fmu, work / f"{model.name}-unzipped")
    md = read_model_description(str(folder))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    vr_u = [vrs[e] for v in model.inputs for e in v.element_names()]
    vr_y = [vrs[e] for v in model.outputs for e in v.element_names()]
    lib = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    cmd = [str(exe), str(lib), md.guid, repr(model.step), str(steps), str(len(vr_u)), str(len(vr_y))]
    out = subprocess.run([*cmd, *map(str, vr_u + vr_y)], capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(f"harness failed ({out.returncode}): {out.stderr}")
    full, bare, full_cpu, late, _ = out.stdout.split()
    return float(full), float(bare), float(full_cpu), float(late)


def casadi_step_cost(model, steps: int) -> float:
    """The same step (output, then update) evaluated by CasADi from Python."""
    p = model.default_parameters()
    x = np.asarray(model.initial(p)).reshape(-1)
    u = model.default_inputs()
    t0 = time.perf_counter()
    for k in range(steps):
        model.output(x, u, p, float(k))
        x = model.update(x, u, p, float(k))
    return (time.perf_counter() - t0) / steps


def fmpy_step_cost(fmu: Path, model, steps: int) -> float:
    """The FMU stepped from Python by fmpy (set inputs, get outputs, doStep)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    vr_u = [vrs[e] for v in model.inputs for e in v.element_names()]
    vr_y = [vrs[e] for v in model.outputs for e in v.element_names()]
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    u = list(model.default_inputs())
    t0 = time.perf_counter()
    for k in range(steps):
        if vr_u:
            slave.setReal(vr_u, u)
        slave.getReal(vr_y)
        slave.doStep(k * model.step, model.step)
    cost = (time.perf_counter() - t0) / steps
    slave.terminate()
    slave.freeInstance()
    return cost


def build_times(model, work: Path) -> tuple[float, float, Path]:
    from zerog_fmu.fmu import build_fmu_result

    cold = build_fmu_result(model, work / f"{model.name}.fmu", cache=False, progress=False)
    build_fmu_result(model, work / f"{model.name}.fmu", cache=True, progress=False)  # fills the cache
    cached = build_fmu_result(model, work / f"{model.name}-again.fmu", cache=True, progress=False)
    assert cached.cached
    return cold.seconds, cached.seconds, cold.path


def shipped_models() -> dict[str, object]:
    from zerog_fmu.compiler.assemble import compile_diagram
    from zerog_fmu.core.diagnostics import DiagramError

    found = {}
    for path in sorted((REPO / "diagrams").rglob("*.yaml")):
        if "scenarios" in path.parts:
            continue
        name = f"diagrams/{path.relative_to(REPO / 'diagrams').as_posix()}"
        try:
            found[name] = compile_diagram(path)
        except DiagramError:
            pass  # not a diagram that compiles on its own (an experiment file, an open subsystem)
        except Exception as e:  # a crash of the diagram compiler: say so, measure the others
            print(f"{name}: not measured, compile_diagram raised {type(e).__name__}: {e}", file=sys.stderr)
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000, help="steps of the C measurement")
    parser.add_argument("--py-steps", type=int, default=5_000, help="steps of the Python peers")
    parser.add_argument("--only", default="", help="measure only the models whose label contains this")
    args = parser.parse_args()

    from zerog_fmu.compiler.assemble import compile_diagram

    with tempfile.TemporaryDirectory(prefix="zerog-bench-") as tmp:
        work = Path(tmp)
        os.environ["ZEROG_CACHE"] = str(work / "cache")
        models = {f"tests: {name}": make() for name, make in MODELS.items() if name != "growth"}
        models["six-joint controller (stand-in, 1.8-1.9)"] = compile_diagram(write_master6(work / "master6"))
        models.update(shipped_models())
        models = {label: m for label, m in models.items() if args.only in label}
        exe = compile_harness(work)
        head = (
            f"{'model':<44} {'nx':>4} {'nu':>4} {'ny':>4} {'np':>4} {'cold s':>7} {'cached s':>8} "
            f"{'C step us':>9} {'(CPU us)':>8} {'C doStep us':>11} {'get,set,step':>12} {'casadi-py us':>12} {'fmpy us':>8} {'py/C':>6} {'fmpy/C':>7}"
        )
        print(head)
        print("-" * len(head))
        master = plant = None
        for label, model in models.items():
            cold, cached, fmu = build_times(model, work)
            full, bare, full_cpu, late = c_step_cost(exe, fmu, model, work, args.steps)
            py = casadi_step_cost(model, args.py_steps)
            fm = fmpy_step_cost(fmu, model, args.py_steps)
            print(
                f"{label:<44} {model.nx:>4} {model.nu:>4} {model.ny:>4} {model.np_:>4} {cold:>7.2f} {cached:>8.3f} "
                f"{full * 1e6:>9.3f} {full_cpu * 1e6:>8.3f} {bare * 1e6:>11.3f} {late * 1e6:>12.3f} {py * 1e6:>12.1f} {fm * 1e6:>8.1f} {py / full:>6.0f} "
                f"{fm / full:>7.0f}"
            )
            if "six-joint" in label or "master" in label:
                master = (label, full)
            if label.endswith("plant.yaml"):
                plant = (label, full)
        for found, budget in ((master, 10e-6), (plant, 8e-6)):
            if found:
                verdict = "within" if found[1] <= budget else "OVER"
                print(
                    f"\n{found[0]}: {found[1] * 1e6:.3f} us per step, {verdict} the {budget * 1e6:.0f} us budget "
                    f"({found[1] / 1e-3 * 100:.3f} % of the 1 ms real-time step)"
                )
        print(
            "C step: set inputs + get outputs + doStep, timed in C (wall clock; CPU: the thread's CPU time); "
            "C doStep: doStep alone; get,set,step: the runtime's order for an FMU whose outputs do not depend "
            "on its inputs (the robot's), in which the next state cannot be computed with the outputs;"
        )
        print(
            "casadi-py: output() and update() from Python; fmpy: the FMU stepped through fmpy's ctypes calls."
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
