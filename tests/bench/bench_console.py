"""Console benchmark (run by hand, not collected by pytest):

    python tests/bench/bench_console.py [--seconds 10] [--cycles 3] [--system FILE] [--signals PATTERN ...]
                                        [--layout FILE] [--no-web] [--flood N] [--fifo]

One runtime (`zerog run SYSTEM --realtime --console 127.0.0.1:0`, paced at 1 kHz, recording on) and,
in this process, a console that goes through three phases of ``--seconds`` each, ``--cycles``
times: *no console* (nothing attached), *subscribed*: attached and subscribed to every signal of
the Master (``--signals``, default ``MASTER.*``) at 100 Hz (decimation 10), decoding the stream,
and *+ status*: the same and polling ``status`` at 10 Hz, as a console window would, then *web
page*: the browser console (``zerog console ENDPOINT web``, a process of its own) with its page
open in a headless Chromium on the Scopes tab, streaming every scope of the layout (``--layout``,
default diagrams/console.yaml for the emulation's Master) at 20 refreshes a second; the web console
and the browser are started before and stopped after the phase; then *flood*: ``--flood`` (300)
TCP connections held open to the console port (re-opened as the console drops the excess) and a
garbage frame every 10 ms, nothing else attached. The loop's lateness and step cost per phase
come exactly from the run's recording (telemetry columns), so both are measured in the same run on
the same machine, interleaved to cancel drifts of the background load; 0.5 s at each phase
boundary is left out (connect and disconnect are in neither phase).

Beside the lateness, the CPU share of one core taken by each process of the run over the whole
measurement (from /proc: user + system time / wall time): the loop's process, the recorder's
writer (recording every signal at 1 kHz into recording.mat) and the console server, with the
number of recorded values per second and the recording's bytes per value.

The system: ``--system``, else diagrams/systems/emulation.yaml when it loads, else the shipped
diagrams/master.yaml and plant.yaml built as two FMUs (recording every signal), else the runtime
benchmark's two 6-joint C FMUs (a controller stand-in ``ctl`` and the plant behind the I/O block).
The Master is the first FMU of the system.

``--fifo``: the loop as the lab runs it (``zerog run ... --fifo``: SCHED_FIFO, pinned to the last
CPU, memory locked; needs the privilege), the console, the web console and the browser at normal
priority beside it.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests" / "runtime"))
sys.path.insert(0, str(REPO / "tests" / "bench"))

from bench_runtime import SYSTEM as FALLBACK  # noqa: E402  (the runtime benchmark's two-FMU system)

from zerog_fmu.runtime.console_client import ConsoleClient  # noqa: E402
from zerog_fmu.runtime.recorder import read_signals  # noqa: E402

MARGIN_STEPS = 500


def relaxed(system: Path, work: Path) -> Path:
    """A copy of ``system`` in ``work`` (paths made absolute) whose overrun policy never faults: on a
    loaded machine a fault would leave the Master unstepped and the phases not comparable."""
    import yaml

    data = yaml.safe_load(system.read_text())
    nodes = list((data.get("fmus") or {}).values()) + [((data.get("io") or {}).get("plant") or {})]
    for node in nodes:
        for key in ("fmu", "diagram"):
            if key in node:
                node[key] = str((system.parent / node[key]).resolve())
    data.setdefault("safety", {})["overrun"] = {"grace": "0 s", "hold": False, "max_consecutive": 10**6}
    data["record"] = {"signals": (data.get("record") or {}).get("signals", "all"), "mat": False}
    path = work / system.name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def pick_system(given: str | None, work: Path) -> Path:
    if given:
        return relaxed(Path(given), work)
    emulation = REPO / "diagrams" / "systems" / "emulation.yaml"
    if emulation.is_file():
        from zerog_fmu.commands.fmu_builder import builder_beside
        from zerog_fmu.runtime.system import load_system

        try:
            load_system(emulation, builder_beside(emulation))
            return relaxed(emulation, work)
        except Exception as e:  # not buildable here yet: fall back, and say so
            print(f"(diagrams/systems/emulation.yaml not usable: {str(e).splitlines()[0]}; using a fallback)")
    try:  # the shipped Master and plant diagrams as two FMUs, as tests/console/test_emulation_console.py
        from tests.console.test_emulation_console import SYSTEM as EMULATION
        from zerog_fmu.compiler.assemble import compile_diagram
        from zerog_fmu.fmu import build_fmu

        fmus = {
            n: build_fmu(
                compile_diagram(REPO / "diagrams" / f"{n}.yaml"),
                work / f"{n}.fmu",
                fmi_version=2,
                progress=False,
            )
            for n in ("master", "plant")
        }
        path = work / "emulation_console.yaml"
        path.write_text(
            EMULATION.format(**fmus).replace(
                "record: {signals: [plant.q, plant.w, plant.tauI, master.u, master.tauId], mat: false}",
                "record: {mat: false}",
            )
        )
        return path
    except Exception as e:
        print(
            f"(the shipped master.yaml and plant.yaml did not build: {str(e).splitlines()[0]}; using the "
            "runtime benchmark's C FMUs)"
        )
    import fmu_factory

    fmu = fmu_factory.build_c_fmu(fmu_factory.joints6(), 2, work)
    path = work / "console_bench.yaml"
    path.write_text(FALLBACK.format(fmu=fmu))
    return path


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def helpers(pid: int) -> dict[str, int]:
    """The runtime's helper processes: {"recorder writer": pid, "console server": pid}."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmd = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid and "zerog_fmu.runtime.recorder" in cmd:
            out["recorder writer"] = int(stat.parent.name)
        elif ppid == pid and "zerog_fmu.runtime.console_process" in cmd:
            out["console server"] = int(stat.parent.name)
    return out


class Runtime:
    def __init__(self, system: Path, out: Path, seconds: float, *extra: str):
        cmd = [
            sys.executable,
            "-m",
            "zerog_fmu.cli",
            "run",
            str(system),
            "--realtime",
            "--duration",
            f"{seconds:g} s",
            "-o",
            str(out),
            "-q",
            "--console",
            "127.0.0.1:0",
            *extra,
        ]
        self.out = out
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.endpoint = ""
        self.lines: list[str] = []
        ready = threading.Event()

        def drain():
            for line in self.proc.stderr:
                self.lines.append(line)
                m = re.search(r"console listening on (\S+)", line)
                if m:
                    self.endpoint = m.group(1)
                    ready.set()
            ready.set()

        threading.Thread(target=drain, daemon=True).start()
        if not ready.wait(120) or not self.endpoint:
            self.proc.kill()
            raise SystemExit("the runtime did not start:\n" + "".join(self.lines))

    def mark(self) -> int:
        """The loop's current step (a short connection: ping, bye)."""
        with ConsoleClient(self.endpoint, client="bench-mark") as con:
            return con.request("ping")["step"]

    def stop(self) -> str:
        self.proc.send_signal(signal.SIGTERM)
        out, _ = self.proc.communicate(timeout=120)
        return out


def console_phase(endpoint: str, signals: list[str], seconds: float, status_hz: float) -> dict:
    """Attached and subscribed at 100 Hz, decoding every sample; polling status at ``status_hz``."""
    from zerog_fmu.runtime.console_protocol import decode_samples

    with ConsoleClient(endpoint, client="bench-console", timeout=10) as con:
        sub = con.subscribe(signals, decimation=10)
        rows, end, next_status, steps = 0, time.monotonic() + seconds, 0.0, []
        while time.monotonic() < end:
            msg = con.next_message(0.05)
            if msg is not None and msg.get("type") == "samples" and msg["rows"]:
                data = decode_samples(msg)
                rows += len(data)
                steps.append(data[:, 0])
                sub.dropped = msg["dropped"]
            if status_hz and time.monotonic() >= next_status:
                con.status()
                next_status = time.monotonic() + 1 / status_hz
        all_steps = np.concatenate(steps) if steps else np.zeros(0)
        gaps = int(np.sum(np.diff(all_steps) != 10)) if len(all_steps) > 1 else 0
        return {"columns": len(sub.columns) - 1, "rows": rows, "dropped": sub.dropped, "gaps": gaps}


class Flood:
    """``connections`` TCP connections opened to the console endpoint and held idle, re-opened when
    the console drops them (it caps its clients), and every 10 ms a garbage frame on one of them:
    what a port scanner or a broken client does. The loop must not notice (issue 10, item 3)."""

    def __init__(self, endpoint: str, connections: int = 300):
        import socket

        host, port = endpoint.rsplit(":", 1)
        self.address, self.connections, self.socket = (host, int(port)), connections, socket
        self.opened = self.refused = self.garbage = 0
        self.stop_flag = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _connect(self):
        try:
            s = self.socket.create_connection(self.address, timeout=1.0)
            s.setblocking(False)
            self.opened += 1
            return s
        except OSError:
            self.refused += 1
            return None

    def _run(self) -> None:
        socks: list = []
        rng = np.random.default_rng(5)
        while not self.stop_flag.is_set():
            socks = [s for s in socks if s is not None and s.fileno() >= 0]
            while len(socks) < self.connections and not self.stop_flag.is_set():
                socks.append(self._connect())
                socks = [s for s in socks if s is not None]
            if socks:
                s = socks[int(rng.integers(len(socks)))]
                try:
                    s.send(rng.bytes(int(rng.integers(1, 2048))))
                    self.garbage += 1
                except OSError:
                    s.close()
                    socks.remove(s)
            time.sleep(0.01)
        for s in socks:
            s.close()

    def close(self) -> dict:
        self.stop_flag.set()
        self.thread.join(10)
        return {"opened": self.opened, "refused": self.refused, "garbage": self.garbage}


COUNT_REFRESHES = """
let first = null;
for (const root of Bokeh.documents[0].roots())
  for (const m of root.references())
    if (!first && m.name === 'scopes' && m.data.t.length > 1) first = m;
if (!first) return false;  // the Scopes tab is made when first shown: not there yet
window.zerogRefreshes = 0;
first.streaming.connect(() => window.zerogRefreshes++);
first.change.connect(() => window.zerogRefreshes++);
return true;
"""


class WebPhase:
    """The web console process and a headless Chromium with its page on the Scopes tab."""

    def __init__(self, endpoint: str):
        from tests.web.browser import Browser, WebConsole

        self.web = WebConsole(endpoint)
        self.browser = Browser()
        b = self.browser
        b.open(self.web.url)
        b.ready()
        b.tab("tabs", "Scopes")
        b.wait(lambda: b.js("return document.readyState") == "complete")
        b.wait(lambda: b.js(COUNT_REFRESHES), timeout=60.0, what="a scope with data")  # counts one scope
        self.started = time.monotonic()

    def pids(self) -> list[int]:
        """The web console's and the browser's processes (Chromium's are the driver's descendants)."""
        service = self.browser.driver.service.process.pid
        return [self.web.proc.pid, *_descendants(service)]

    def close(self) -> dict:
        seconds = time.monotonic() - self.started
        refreshes = self.browser.js("return window.zerogRefreshes") or 0
        self.browser.close()
        self.web.stop()
        return {"refreshes_per_s": refreshes / seconds}


def _descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def stats(rec: dict, ranges: list[tuple[int, int]]) -> dict:
    steps = rec["step"].astype(int)
    mask = np.zeros(len(steps), bool)
    for a, b in ranges:
        mask |= (steps >= a + MARGIN_STEPS) & (steps < b - MARGIN_STEPS)
    late, ex = rec["late_us"][mask], rec["exec_us"][mask]
    return {
        "steps": int(mask.sum()),
        "p50": float(np.percentile(late, 50)),
        "p99": float(np.percentile(late, 99)),
        "p99.9": float(np.percentile(late, 99.9)),
        "max": float(late.max()),
        "overruns": int(rec["overrun"][mask].sum()),
        "exec p50": float(np.percentile(ex, 50)),
        "exec p99": float(np.percentile(ex, 99)),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each phase (s)")
    ap.add_argument("--cycles", type=int, default=3, help="no-console / console cycles")
    ap.add_argument("--system", help="system file (default: see above)")
    ap.add_argument("--signals", nargs="+", help="what the console subscribes to (default: MASTER.*)")
    ap.add_argument(
        "--layout", help="console layout (default: diagrams/console.yaml when the Master is master.yaml)"
    )
    ap.add_argument("--no-web", action="store_true", help="leave out the web console's phase")
    ap.add_argument("--flood", type=int, default=300, help="connections of the flood phase (0: leave it out)")
    ap.add_argument(
        "--fifo", action="store_true", help="the loop at real-time priority, as in the lab (zerog run --fifo)"
    )
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="zerog-bench-console-"))
    system = pick_system(args.system, work)
    layout = args.layout or (REPO / "diagrams" / "console.yaml")
    web = not args.no_web
    if web:
        from tests.web.browser import CHROMEDRIVER, CHROMIUM

        if CHROMIUM is None or CHROMEDRIVER is None:
            print("(no Chromium here: apt-get install chromium chromium-driver; the web phase is left out)")
            web = False
    total = (3 + web + bool(args.flood)) * args.cycles * (args.seconds + 30) + 30
    priority = ["--fifo"] if args.fifo else []
    try:
        rt = Runtime(system, work / "out", total, "--console-layout", str(layout), *priority)
    except SystemExit as e:  # a layout that does not fit this system
        print(f"(the layout {layout} does not fit {system.name}: {str(e).splitlines()[-1]}; without it)")
        rt = Runtime(system, work / "out2", total, *priority)
    time.sleep(2.0)  # start-up transients (the recorder's process, first pages) out of the way
    with ConsoleClient(rt.endpoint, client="bench-setup") as con:
        names = con.signals()["signals"]
    procs = {"loop process": rt.proc.pid, **helpers(rt.proc.pid)}
    cpu0, wall0 = {k: cpu_s(p) for k, p in procs.items()}, time.monotonic()
    master = names[0].split(".", 1)[0]
    signals = args.signals or [f"{master}.*"]
    phases: dict[str, list[tuple[int, int]]] = {
        "no console": [],
        "subscribed @100 Hz": [],
        "+ status @10 Hz": [],
    }
    if web:
        phases["web page @20 Hz"] = []
    if args.flood:
        phases[f"flood of {args.flood}"] = []
    streams, pages, floods = [], [], []
    web_cpu, web_wall = 0.0, 0.0
    for _ in range(args.cycles):
        for label in phases:
            if label.startswith("web"):
                page = WebPhase(rt.endpoint)
                pids = page.pids()
                c0 = sum(cpu_s(p) for p in pids if Path(f"/proc/{p}").exists())
                a, t0 = rt.mark(), time.monotonic()
                time.sleep(args.seconds)
                phases[label].append((a, rt.mark()))
                web_cpu += sum(cpu_s(p) for p in pids if Path(f"/proc/{p}").exists()) - c0
                web_wall += time.monotonic() - t0
                pages.append(page.close())
                continue
            a = rt.mark()
            if label.startswith("flood"):
                flood = Flood(rt.endpoint, args.flood)
                time.sleep(args.seconds)
                floods.append(flood.close())
            elif label == "no console":
                time.sleep(args.seconds)
            else:
                streams.append(
                    console_phase(rt.endpoint, signals, args.seconds, 10.0 if "status" in label else 0)
                )
            phases[label].append((a, rt.mark()))
    share = {k: (cpu_s(p) - cpu0[k]) / (time.monotonic() - wall0) for k, p in procs.items()}
    rt.stop()
    rec = read_signals(rt.out)
    results = {label: stats(rec, ranges) for label, ranges in phases.items()}
    cols = streams[0]["columns"]
    print(
        f"\nsystem {system.name}: a console subscribed to {' '.join(signals)} ({cols} signals) at 100 Hz, "
        f"then also polling status at 10 Hz; {args.cycles} x {args.seconds:g} s per phase, interleaved; "
        f"CPUs {os.cpu_count()}, load {os.getloadavg()[0]:.2f}; "
        f"the loop at {'SCHED_FIFO, pinned' if args.fifo else 'normal priority'}"
    )
    print(
        f"stream: {sum(s['rows'] for s in streams)} rows received, {sum(s['dropped'] for s in streams)} dropped, "
        f"{sum(s['gaps'] for s in streams)} gaps in the step sequence"
    )
    keys = ["steps", "p50", "p99", "p99.9", "max", "overruns", "exec p50", "exec p99"]
    print(f"{'loop at 1 kHz (us)':24s}" + "".join(f"{k:>10s}" for k in keys))
    base = results["no console"]
    for label, s in results.items():
        print(
            f"{label:24s}"
            + "".join(f"{s[k]:10.0f}" if k in ("steps", "overruns") else f"{s[k]:10.1f}" for k in keys)
        )
    for label, s in list(results.items())[1:]:
        ratio = [s[k] / base[k] if base[k] else float("nan") for k in keys]
        print(f"{'ratio ' + label.split(' @')[0] + ' / none':24s}" + "".join(f"{r:10.2f}" for r in ratio))
    values, rows = len(rec), len(rec["step"])
    size = (rt.out / "recording.mat").stat().st_size
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "zerog_fmu.cli", "export", str(rt.out), "-o", str(work / "x.mat")],
        check=True,
        capture_output=True,
    )
    packed = ((work / "x.mat").stat().st_size, time.perf_counter() - t)
    print(
        f"\nrecording: {rows} rows x {values} columns: {size / (rows * values):.2f} bytes per value "
        f"({size / 1e6:.1f} MB); compressed (zerog export -o x.mat, gzip + shuffle, {packed[1]:.1f} s): "
        f"{packed[0] / (rows * values):.2f} bytes per value ({packed[0] / 1e6:.1f} MB)"
    )
    print(f"{'CPU share of one core':24s}{'share':>10s}{'/ loop':>10s}")
    for k, v in share.items():
        print(f"{k:24s}{100 * v:9.1f}%{v / share['loop process']:10.2f}")
    if floods:
        print(
            f"\nflood: {sum(f['opened'] for f in floods)} connections opened, {sum(f['refused'] for f in floods)} "
            f"refused, {sum(f['garbage'] for f in floods)} garbage frames sent, over {len(floods)} phases"
        )
    if pages:
        v = web_cpu / web_wall
        print(
            f"{'web console + Chromium':24s}{100 * v:9.1f}%{v / share['loop process']:10.2f}  (during its phases)"
        )
        rates = [p["refreshes_per_s"] for p in pages]
        print(
            f"\nweb page: {min(rates):.1f} to {max(rates):.1f} scope refreshes per second in the browser (goal >= 20)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
