"""Benchmark of campaigns (run by hand: ``python tests/bench/bench_campaign.py``).

1. Speed-up: 16 runs of the lag diagram (tests/campaign/lag.yaml) of about half a second each,
   serially in this process and on an embedded LocalCluster of 2 worker processes, measured in
   the same run. Goal: >= 1.8x on 2 cores. The scheduling overhead per run is what the cluster's
   wall time adds to the runs' own time on their workers, (wall x workers - sum of run times) / runs,
   measured on these runs and on runs of almost no work. Goal: < 0.3 s.
2. Scale: 1000 short runs of the same diagram on 2 workers: the store holds 1000 rows, and the
   memory of the client and of the workers (RSS, sampled every 100 results) stays flat.
3. Emulation runs: three runs of each scenario (``--experiment``, 60 s by default; the robustness
   table's are 300 s; push scales 0.98, 1, 1.02) inside a campaign on the 2 workers: the Master and
   robot FMUs on the runtime in fast mode, with the robustness table's figures. Its processor time
   is the run thread's (the calibration, the runtime, the ideal spacecraft and the metrics). A
   worker's first run also pays what a process pays once (importing scipy.signal, loading the
   FMUs' libraries): shown apart from the later runs, which are what a campaign's runs cost.
   Goal: <= 3 s of one core per 60 s simulated. The setup (compiling, FMUs from the build cache)
   is shown apart.

Prints a table; the cluster's start-up time is shown apart (it is paid once per campaign).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LAG = REPO / "tests" / "campaign" / "lag.yaml"


def write_campaign(folder: Path, name: str, duration: str, taus: list[float]) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(
        f"campaign: {name}\nrun: {{diagram: {LAG}, duration: {duration}}}\nspace:\n  grid:\n"
        f"    tau: {taus}\nfigures:\n  y_final: {{signal: y, reduce: final}}\n  y_rms: {{signal: y, reduce: rms}}\n"
    )
    return path


def emulation_campaign(folder: Path, duration: str) -> Path:
    """The robustness table's figures (its file as the base), one run of each scenario."""
    path = folder / "emulation.yaml"
    base = REPO / "diagrams" / "campaigns" / "robustness.yaml"
    path.write_text(
        f"campaign: emulation\nbase: {base}\nrun: {{duration: {duration}}}\n"
        "space:\n  grid:\n    master.satellite_mass: [150]\n    push_scale: [0.98, 1, 1.02]\n"
        "    direction: {cases: {xyz: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}}\n"
    )
    return path


def run(path: Path, out: Path, engine, on_result=None):
    from zerog_fmu.campaign.check import check_campaign
    from zerog_fmu.campaign.runner import run_planned
    from zerog_fmu.campaign.store import Store

    diag, checked = check_campaign(path)
    diag.raise_if_errors()
    assert checked is not None
    with Store(out) as store:
        store.set_space(r.key for r in checked.runs)
        t0 = time.perf_counter()
        summary = run_planned(checked, checked.runs, store, engine, quiet=True, on_result=on_result)
        wall = time.perf_counter() - t0
        rows = store.count()
    return summary, wall, rows


def rss_mb(pid: int) -> float:
    import psutil

    return psutil.Process(pid).memory_info().rss / 2**20


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument(
        "--duration", default="6000 s", help="simulated time of one speed-up run (10 ms steps)"
    )
    parser.add_argument("--many", type=int, default=1000)
    parser.add_argument("--experiment", default="60 s", help="simulated time of each emulation run")
    args = parser.parse_args()
    import psutil

    from zerog_fmu.campaign.execute import Engine

    tmp = Path(tempfile.mkdtemp(prefix="zerog-bench-campaign-"))
    taus = [round(0.1 + 0.05 * i, 3) for i in range(args.runs)]
    work = write_campaign(tmp, "speed", args.duration, taus)
    tiny = write_campaign(tmp, "tiny", "0.1 s", [round(0.1 + 0.01 * i, 3) for i in range(args.runs * 4)])

    with Engine(workers=0) as serial:
        s_sum, s_wall, _ = run(work, tmp / "serial", serial)
    t0 = time.perf_counter()
    with Engine(workers=2) as cluster:
        startup = time.perf_counter() - t0
        c_sum, c_wall, _ = run(work, tmp / "cluster", cluster)
        t_sum, t_wall, _ = run(tiny, tmp / "tiny", cluster)
        workers = cluster.capacity
        overhead = (c_wall * workers - c_sum.worker_s) / c_sum.made
        overhead_tiny = (t_wall * workers - t_sum.worker_s) / t_sum.made
        # 1000 runs, memory sampled every 100 results
        many = write_campaign(tmp, "many", "1 s", [round(0.01 + 0.001 * i, 4) for i in range(args.many)])
        children = [p.pid for p in psutil.Process().children(recursive=True)]
        samples: list[tuple[int, float, float]] = []
        count = [0]

        def sample(_result) -> None:
            count[0] += 1
            if count[0] % 100 == 0:
                worker_mb = max(rss_mb(pid) for pid in children if psutil.pid_exists(pid))
                samples.append((count[0], rss_mb(os.getpid()), worker_mb))

        m_sum, m_wall, m_rows = run(many, tmp / "many", cluster, on_result=sample)
        emulation = emulation_campaign(tmp, args.experiment)
        e_sum, e_wall, _ = run(emulation, tmp / "emulation", cluster)

    load = os.getloadavg()[0]
    print(
        f"\ncampaign benchmark ({os.cpu_count()} cores, load average {load:.1f} at the end; runs of the lag diagram, {args.duration} at 10 ms each)\n"
    )
    print(
        f"{'case':<40}{'runs':>6}{'wall [s]':>10}{'per run [s]':>13}{'cpu/run [s]':>13}{'cores used':>12}{'ratio':>8}"
    )
    for label, summ, wall in (
        ("serial, in this process", s_sum, s_wall),
        ("LocalCluster, 2 workers", c_sum, c_wall),
    ):
        ratio = s_wall / wall
        goal = "  goal >= 1.8" if summ is c_sum else ""
        print(
            f"{label:<40}{summ.made:>6}{wall:>10.2f}{wall / summ.made:>13.3f}{summ.cpu_s / summ.made:>13.3f}"
            f"{summ.cpu_s / wall:>12.2f}{ratio:>8.2f}{goal}"
        )
    print(
        f"{'  the same with the cluster start-up':<40}{c_sum.made:>6}{c_wall + startup:>10.2f}{'':>38}{s_wall / (c_wall + startup):>8.2f}"
    )
    share = (c_sum.cpu_s / c_wall) / (s_sum.cpu_s / s_wall)
    print(
        f"processor time the machine gave: {c_sum.cpu_s / c_wall:.2f} cores to the cluster, {s_sum.cpu_s / s_wall:.2f} to the serial run "
        f"(ratio {share:.2f}: the speed-up a quiet machine would show, less the overhead)"
    )
    print(f"\ncluster start-up {startup:.2f} s (once per campaign)")
    print(
        f"scheduling overhead per run: {overhead:.3f} s on these runs, {overhead_tiny:.3f} s on runs of "
        f"{t_sum.worker_s / t_sum.made * 1e3:.1f} ms ({t_sum.made} runs)  goal < 0.3 s"
    )
    print(
        f"\n{args.many} runs of 1 s: {m_rows} rows in the store, {m_sum.counts}, {m_wall:.1f} s "
        f"({m_wall / m_sum.made * 1e3:.1f} ms per run)"
    )
    print(f"{'results':>8}{'client RSS [MB]':>17}{'worker RSS [MB]':>17}")
    for n, client_mb, worker_mb in samples:
        print(f"{n:>8}{client_mb:>17.1f}{worker_mb:>17.1f}")
    if samples:
        grow_client = samples[-1][1] - samples[0][1]
        grow_worker = samples[-1][2] - samples[0][2]
        print(
            f"growth from result 100 to {samples[-1][0]}: client {grow_client:+.1f} MB, worker {grow_worker:+.1f} MB"
        )
    from zerog_fmu.campaign.store import Store
    from zerog_fmu.core.quantities import parse_duration

    simulated = float(parse_duration(args.experiment, "--experiment"))
    print(
        f"\nemulation runs of {simulated:g} s in a campaign ({e_sum.counts}; {e_wall:.1f} s with the setups):"
    )
    print(
        f"{'scenario':<12}{'worker':<24}{'its run':>8}{'wall [s]':>10}{'cpu [s]':>10}{'cpu per 60 s [s]':>18}"
    )
    first: list[float] = []
    later: list[float] = []
    with Store(tmp / "emulation", create=False) as store:
        rows = sorted(store.rows(), key=lambda r: r.finished)
    seen: dict[str, int] = {}
    for r in rows:
        order = seen[r.worker or ""] = seen.get(r.worker or "", 0) + 1
        per_60 = (r.cpu_s or math.inf) * 60 / simulated
        (first if order == 1 else later).append(per_60)
        print(
            f"{r.scenario:<12}{r.worker or '-':<24}{order:>8}{r.wall_s or math.nan:>10.2f}"
            f"{r.cpu_s or math.nan:>10.2f}{per_60:>18.2f}"
        )
    print(
        f"cpu per 60 s simulated: a worker's first run {max(first, default=math.nan):.2f} s (worst), "
        f"its later runs {max(later, default=math.nan):.2f} s (worst), {sum(later) / max(len(later), 1):.2f} s (mean)"
    )
    print(
        f"goal: <= 3 s of one core per 60 s simulated (later runs); {'met' if later and max(later) <= 3 else 'NOT met'}"
    )
    ok = s_wall / c_wall >= 1.8 and overhead < 0.3 and m_rows == args.many
    print("\ngoals met" if ok else "\ngoals NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
