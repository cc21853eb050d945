"""Deadlines benchmark (run by hand, not collected by pytest): the runtime beside a bare C pacing loop.

    python tests/bench/bench_deadlines.py [--seconds 10] [--repeat 2] [--loads quiet,loaded]
        [--modes normal,fifo] [--system FILE] [--python PY ...] [--fifo-minutes 10]

Per phase, in the same run and at the same moments, two loops pace at 1 kHz on absolute deadlines:

* a bare C loop, built here with the system compiler (``cc``): ``clock_nanosleep(CLOCK_MONOTONIC,
  TIMER_ABSTIME)`` on ``t0 + k P``, as cyclictest does, with the runtime's re-anchoring rule (a step
  starting more than ``resync_after`` = 10 periods late re-anchors the deadlines), and nothing else;
* the runtime: ``zerog run SYSTEM --realtime`` (default diagrams/systems/emulation.yaml, its FMUs
  built as ``zerog run`` builds them), recording every signal, the console off, an overrun policy
  that measures instead of stopping.

Phases: ``quiet`` (whatever else the machine runs) and ``loaded`` (plus the standard background
load the benchmark starts itself: one CPU-bound process and one process writing to disk with
fsync), each at ``normal`` priority (no pinning) and ``fifo`` (SCHED_FIFO 80, memory locked, the
two loops pinned to different CPUs, when permitted: the table says what the OS granted). The CPUs
swap between repetitions (the runtime on the last CPU and the C loop on the first in even ones,
the other way round in odd ones): a virtual machine may deliver all its disk interrupts to one CPU
(here: the block device's to CPU 1), and the disk load then interrupts whichever loop sits there.
Each fifo phase prints the device interrupts each loop's CPU took (``/proc/interrupts``). A step is *late* when it starts more than one period after its deadline (the
issue's definition); lateness percentiles are exact, from every step (the runtime's from its
recording). The C loop runs first and longer; only its steps within the runtime's loop (by the
wall clock) are compared. The load average is printed per phase: on a shared machine compare the
ratios, not the absolute figures, and repeat.

``--python PY`` (repeatable) runs the runtime of other installs too, in the same phases (e.g. the
branch point's, in a virtual environment of its own), to measure a change before and after in one
session. ``--fifo-minutes N``: one more run of N minutes, quiet, SCHED_FIFO (goal: 0 late steps).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
EMULATION = REPO / "diagrams" / "systems" / "emulation.yaml"
FIFO_PRIORITY = 80

PACE_C = r"""
#define _GNU_SOURCE
#include <errno.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

static int64_t ns(clockid_t c) { struct timespec t; clock_gettime(c, &t); return t.tv_sec * 1000000000LL + t.tv_nsec; }

/* pace PERIOD_NS STEPS RESYNC_AFTER OUT [FIFO_PRIORITY CPU]: OUT gets per step (lateness, wake) ns */
int main(int argc, char **argv) {
    int64_t period = atoll(argv[1]);
    long steps = atol(argv[2]);
    int64_t resync = atoll(argv[3]) * period;
    int prio = argc > 5 ? atoi(argv[5]) : 0, cpu = argc > 6 ? atoi(argv[6]) : -1;
    if (cpu >= 0) {
        cpu_set_t set; CPU_ZERO(&set); CPU_SET(cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set)) perror("pace: sched_setaffinity");
    }
    if (prio > 0) {
        struct sched_param sp = {.sched_priority = prio};
        if (sched_setscheduler(0, SCHED_FIFO, &sp)) perror("pace: sched_setscheduler");
        if (mlockall(MCL_CURRENT | MCL_FUTURE)) perror("pace: mlockall");
    }
    int64_t *out = malloc(2 * steps * sizeof *out);
    memset(out, 0, 2 * steps * sizeof *out);
    int64_t offset = ns(CLOCK_REALTIME) - ns(CLOCK_MONOTONIC);
    int64_t t0 = ns(CLOCK_MONOTONIC) + period, k0 = 0;
    printf("{\"realtime_minus_monotonic_ns\": %lld}\n", (long long)offset);
    fflush(stdout);
    for (long k = 0; k < steps; k++) {
        int64_t d = t0 + (k - k0) * period;
        struct timespec dl = {d / 1000000000LL, d % 1000000000LL};
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &dl, NULL) == EINTR) {}
        int64_t now = ns(CLOCK_MONOTONIC);
        out[2 * k] = now - d;
        out[2 * k + 1] = now;
        if (now - d > resync) { t0 = now; k0 = k; }
    }
    FILE *f = fopen(argv[4], "wb");
    fwrite(out, sizeof *out, 2 * steps, f);
    fclose(f);
    return 0;
}
"""

CPU_HOG = "while True: pass"
DISK_WRITER = """
import os, sys
path, block = sys.argv[1], os.urandom(1 << 20)
while True:
    with open(path, "wb") as f:
        for i in range(256):
            f.write(block)
            if i % 16 == 15:
                f.flush(); os.fsync(f.fileno())
"""


@dataclass
class Loop:
    """One loop's steps in a phase: lateness per step (us)."""

    label: str
    late_us: np.ndarray
    period_us: float
    note: str = ""
    exec_us: np.ndarray | None = None  # the runtime's compute time per step

    @property
    def late_steps(self) -> int:
        return int(np.sum(self.late_us > self.period_us))

    def pct(self, p: float) -> float:
        return float(np.percentile(self.late_us, p)) if self.late_us.size else float("nan")


def build_pace(work: Path) -> Path:
    cc = shutil.which(os.environ.get("CC", "")) or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("no C compiler (cc) to build the bare pacing loop")
    src, exe = work / "pace.c", work / "pace"
    src.write_text(PACE_C)
    subprocess.run([cc, "-O2", "-o", str(exe), str(src)], check=True)
    return exe


def prebuilt_system(system: Path, work: Path) -> Path:
    """``system`` with every FMU as an ``fmu:`` path (its diagrams built as ``zerog run`` builds
    them), the console off, and an overrun policy that never faults (a fault would stop the Master
    and the phases would no longer be comparable)."""
    import yaml

    from zerog_fmu.commands.fmu_builder import builder_beside
    from zerog_fmu.runtime.system import load_system

    spec = load_system(system, builder_beside(system))
    data = yaml.safe_load(system.read_text())
    for name, inst in spec.instances.items():
        data["fmus"][name] = {
            k: v for k, v in data["fmus"][name].items() if k not in ("diagram", "fmi", "fmu")
        } | {"fmu": str(inst.info.path)}
    if spec.plant is not None:
        plant = data["io"]["plant"]
        data["io"]["plant"] = {k: v for k, v in plant.items() if k not in ("diagram", "fmi", "fmu")} | {
            "fmu": str(spec.plant.info.path)
        }
    data.pop("console", None)
    data["safety"] = {**(data.get("safety") or {}), "overrun": {"max_consecutive": 10**9}}
    path = work / f"{system.stem}-prebuilt.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def with_pacing(system: Path, fifo: bool, work: Path, spin: str = "auto", cpu: int = -1) -> Path:
    """The system with its pacing; with ``fifo`` the runtime pinned to ``cpu`` (-1: the last)."""
    import yaml

    data = yaml.safe_load(system.read_text())
    data["pacing"] = {"spin": spin}
    if fifo:
        cpu = cpu if cpu >= 0 else (os.cpu_count() or 1) - 1
        data["pacing"].update(cpu=cpu, priority=FIFO_PRIORITY, lock_memory=True)
    path = work / f"{system.stem}-{'fifo' if fifo else 'normal'}-{spin.replace(' ', '')}-{cpu}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


class Load:
    """The standard background load: one CPU-bound process, one process writing to disk (fsync)."""

    def __init__(self, work: Path):
        self.work = work
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> Load:
        self.procs = [
            subprocess.Popen([sys.executable, "-c", CPU_HOG]),
            subprocess.Popen([sys.executable, "-c", DISK_WRITER, str(self.work / "disk-load.bin")]),
        ]
        time.sleep(1.0)  # let it settle (the page cache fills, the scheduler sees the hog)
        return self

    def __exit__(self, *exc) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()
        (self.work / "disk-load.bin").unlink(missing_ok=True)


def device_interrupts() -> list[int]:
    """Device interrupts taken so far per CPU (/proc/interrupts' numbered lines); [] elsewhere."""
    try:
        lines = Path("/proc/interrupts").read_text().splitlines()
    except OSError:
        return []
    n = len(lines[0].split()) if lines else 0
    totals = [0] * n
    for line in lines[1:]:
        label, _, rest = line.partition(":")
        if not label.strip().isdigit():
            continue
        for i, field in enumerate(rest.split()[:n]):
            totals[i] += int(field) if field.isdigit() else 0
    return totals


def run_phase(
    pace: Path, python: str, system: Path, seconds: float, fifo: bool, out: Path, c_cpu: int = 0
) -> tuple:
    """The C loop (pinned to ``c_cpu`` with ``fifo``) and the runtime at the same moments;
    (C loop, runtime, what the runtime said, device interrupts per CPU during the phase)."""
    period_ns = 1_000_000
    c_seconds = seconds + 6.0  # starts first, ends after the runtime's loop
    c_args = [str(pace), str(period_ns), str(int(c_seconds * 1000)), "10", str(out / "pace.bin")]
    if fifo:
        c_args += [str(FIFO_PRIORITY), str(c_cpu)]
    irq0 = device_interrupts()
    c = subprocess.Popen(c_args, stdout=subprocess.PIPE, text=True)
    offset_ns = json.loads(c.stdout.readline())["realtime_minus_monotonic_ns"]
    rt_cmd = [python, "-m", "zerog_fmu.cli", "run", str(system), "--realtime", "--duration", f"{seconds} s"]
    rt_cmd += ["-o", str(out / "run"), "-q"]
    done = subprocess.run(rt_cmd, capture_output=True, text=True, cwd=str(out))
    c.wait()
    irqs = [b - a for a, b in zip(irq0, device_interrupts())]
    if done.returncode not in (0, 1):
        raise SystemExit(f"the runtime failed ({python}):\n{done.stderr}")
    from zerog_fmu.runtime.recorder import read_signals

    rec = read_signals(out / "run")
    summary = json.loads((out / "run" / "summary.json").read_text())
    started = _dt.datetime.fromisoformat(summary["started"]).timestamp()
    rt_wall = started + rec["wall"]  # the runtime's steps on the wall clock (s)
    raw = np.fromfile(out / "pace.bin", dtype=np.int64).reshape(-1, 2)
    c_wall = (raw[:, 1] + offset_ns) * 1e-9
    inside = (c_wall >= rt_wall[0]) & (c_wall <= rt_wall[-1])
    said = [line for line in done.stderr.splitlines() if line.strip()]
    return (
        Loop("bare C loop", raw[inside, 0] * 1e-3, period_ns / 1e3),
        Loop("runtime", np.asarray(rec["late_us"], float), period_ns / 1e3, "", np.asarray(rec["exec_us"])),
        said,
        irqs,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each phase (s)")
    ap.add_argument("--repeat", type=int, default=2, help="repetitions of the whole set of phases")
    ap.add_argument("--loads", default="quiet,loaded", help="comma list of quiet, loaded")
    ap.add_argument("--modes", default="normal,fifo", help="comma list of normal, fifo")
    ap.add_argument("--system", type=Path, default=EMULATION, help="system file (default: emulation.yaml)")
    ap.add_argument(
        "--python",
        action="append",
        default=[],
        metavar="PY",
        help="also run the runtime of this interpreter's install (repeatable; compare before/after)",
    )
    ap.add_argument(
        "--spin",
        action="append",
        default=[],
        metavar="MARGIN",
        help="also run the runtime with this fixed pacing.spin (e.g. '100 us'; repeatable)",
    )
    ap.add_argument("--fifo-minutes", type=float, default=0.0, help="one more quiet SCHED_FIFO run this long")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="zerog-deadlines-"))
    pace = build_pace(work)
    system = prebuilt_system(args.system.resolve(), work)
    pythons = [sys.executable, *args.python]
    rows = []
    try:
        for rep in range(args.repeat):
            for load in args.loads.split(","):
                for mode in args.modes.split(","):
                    fifo = mode == "fifo"
                    variants = [(py, "auto") for py in pythons] + [(sys.executable, s) for s in args.spin]
                    last = (os.cpu_count() or 1) - 1
                    rt_cpu, c_cpu = (last, 0) if rep % 2 == 0 else (0, last)
                    for i, (py, spin) in enumerate(variants):
                        path = with_pacing(system, fifo, work, spin, rt_cpu)
                        out = work / f"r{rep}-{load}-{mode}-{i}"
                        out.mkdir()
                        if load == "loaded":
                            with Load(work):
                                avg = os.getloadavg()
                                c, rt, said, irqs = run_phase(pace, py, path, args.seconds, fifo, out, c_cpu)
                        else:
                            avg = os.getloadavg()
                            c, rt, said, irqs = run_phase(pace, py, path, args.seconds, fifo, out, c_cpu)
                        label = "runtime" if py == sys.executable else f"runtime [{py}]"
                        label += "" if spin == "auto" else f" spin {spin}"
                        notes = [s for s in said if "priority" in s or "pinned" in s]
                        if fifo and len(irqs) > max(rt_cpu, c_cpu):
                            notes.append(
                                f"device interrupts: the runtime's CPU {rt_cpu} {irqs[rt_cpu]}, "
                                f"the C loop's CPU {c_cpu} {irqs[c_cpu]}"
                            )
                        rt.label, rt.note = label, "; ".join(notes)
                        rows.append((rep, load, mode, avg, c, rt))
                        report_one(rows[-1])
        if args.fifo_minutes > 0:
            path = with_pacing(system, True, work)
            out = work / "fifo-long"
            out.mkdir()
            avg = os.getloadavg()
            c, rt, said, _ = run_phase(pace, sys.executable, path, args.fifo_minutes * 60, True, out)
            rows.append(("long", "quiet", f"fifo {args.fifo_minutes:g} min", avg, c, rt))
            report_one(rows[-1])
        report(rows)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


def report_one(row) -> None:
    rep, load, mode, avg, c, rt = row
    print(
        f"[{rep}] {load:6s} {mode:6s} load {avg[0]:5.2f}: late steps C {c.late_steps} / runtime "
        f"{rt.late_steps}; p99.9 C {c.pct(99.9):.0f} us / runtime {rt.pct(99.9):.0f} us; runtime step "
        f"cost p50 {np.percentile(rt.exec_us, 50):.0f} us" + (f"  ({rt.note})" if rt.note else ""),
        flush=True,
    )


def report(rows) -> None:
    print(f"\n1 kHz, {os.cpu_count()} CPUs; late = a step starting more than one period after its deadline")
    head = (
        f"{'phase':22s} {'load':>5s} {'loop':28s} {'steps':>7s} {'late':>5s} {'p50 us':>8s} {'p99 us':>8s} "
        f"{'p99.9 us':>9s} {'max us':>9s} {'late ratio':>10s} {'p99.9 ratio':>11s}"
    )
    print(head)
    for rep, load, mode, avg, c, rt in rows:
        phase = f"[{rep}] {load} {mode}"
        for loop in (c, rt):
            ratio = "" if loop is c else f"{loop.late_steps / max(c.late_steps, 1):10.2f}"
            r999 = "" if loop is c else f"{loop.pct(99.9) / max(c.pct(99.9), 1e-9):11.2f}"
            print(
                f"{phase:22s} {avg[0]:5.2f} {loop.label[:28]:28s} {loop.late_us.size:7d} {loop.late_steps:5d} "
                f"{loop.pct(50):8.1f} {loop.pct(99):8.1f} {loop.pct(99.9):9.1f} {loop.late_us.max():9.1f} "
                f"{ratio:>10s} {r999:>11s}"
            )
            phase = ""
    print("late ratio = runtime late steps / max(C loop late steps, 1); p99.9 ratio likewise")


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.exit(main())
