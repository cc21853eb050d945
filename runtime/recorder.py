"""Recording off the real-time path: the loop copies each step's row into a ring of rows in shared
memory; a separate writer process (``python -m zerog_fmu.runtime.recorder``) streams them to disk.

Why a process and not a thread: a writer thread formatting CSV would hold the GIL and delay the
loop's wake-ups by up to the interpreter's switch interval. The loop's cost per step is two
``memmove`` calls and one counter store; paced, it never blocks (a full ring drops rows and says
so); as fast as possible (no deadline) it waits for the writer, so no row is lost.

Files in the output directory:

* ``signals.csv``: one row per step: the telemetry columns (``TELEMETRY``) then the recorded
  signals (vectors one column per element, ``io.q[1]``...), full precision; streamed, so a run
  that is killed leaves a readable file up to the last step the writer saw (on SIGTERM/Ctrl-C the
  loop ends cleanly and the file is complete);
* ``events.csv``: faults, lifecycle changes, parameter changes, link and overrun events, one line
  each, flushed as they come;
* ``recording.mat``: the same data for MATLAB, written at the end when scipy is importable
  (scipy is not a runtime dependency: without it the MAT file is skipped and ``summary.json`` says so);
* ``summary.json``: the run's summary.
"""

from __future__ import annotations

import csv
import ctypes
import datetime as _dt
import json
import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# integer columns first (written as integers), then float columns
TELEMETRY_INT = (
    "step",
    "state",
    "fault",
    "overrun",
    "overrun_streak",
    "link_flags",
    "link_streak",
    "limited",
)
TELEMETRY_FLOAT = ("time", "wall", "exec_us", "late_us", "rtt_us")
TELEMETRY = TELEMETRY_INT + TELEMETRY_FLOAT
EVENT_COLUMNS = ("step", "time", "wall_time", "kind", "name", "old", "new", "detail")
HEADER_WORDS = 8  # produced, consumed, columns, capacity, ...


def _shm_dir() -> str:
    return (
        "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else tempfile.gettempdir()
    )


class Recorder:
    """The loop's side: ``row_address()``, ``commit()``, ``event()``; ``close()`` at the end."""

    def __init__(
        self,
        out_dir: Path,
        signal_names: list[str],
        mat: bool = True,
        capacity: int = 1 << 15,
        wait_when_full: bool = False,
    ):
        self.out_dir = Path(out_dir)
        self.wait_when_full = wait_when_full  # fast mode: no deadline to keep, so lose no row
        self.names = list(TELEMETRY) + list(signal_names)
        self.ncols = len(self.names)
        self.capacity = capacity
        self.mat = mat
        self.dropped = 0
        self.events_lost = 0
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        fd, ring = tempfile.mkstemp(prefix="zerog-ring-", dir=_shm_dir())
        os.close(fd)
        self.ring_path = Path(ring)
        shape = (HEADER_WORDS + self.capacity * self.ncols,)
        self.mem = np.memmap(self.ring_path, dtype=np.float64, mode="w+", shape=shape)
        self.header = self.mem[:HEADER_WORDS].view(np.int64)
        self.header[:] = 0
        self.header[2] = self.ncols
        self.header[3] = self.capacity
        self._produced = ctypes.c_int64.from_address(self.mem.ctypes.data)  # header[0], read by the writer
        self._consumed = ctypes.c_int64.from_address(self.mem.ctypes.data + 8)  # header[1], written by it
        self.rows_base = self.mem.ctypes.data + HEADER_WORDS * 8
        self.row_bytes = self.ncols * 8
        self.produced = 0
        (self.out_dir / "columns.json").write_text(json.dumps({"columns": self.names, "int_columns":
                                                               len(TELEMETRY_INT)}))  # fmt: skip
        cmd = [sys.executable, "-m", "zerog_fmu.runtime.recorder", str(self.ring_path), str(self.out_dir)]
        if not self.mat:
            cmd.append("--no-mat")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, start_new_session=True)
        assert self.proc.stdin is not None
        self.stdin = self.proc.stdin
        self.pipe = self.stdin.fileno()
        os.set_blocking(self.pipe, False)

    # --- called by the loop ------------------------------------------------------------------------
    def row_address(self) -> int:
        """Where the next row goes, or 0 if the ring is full (the row is dropped and counted). With
        ``wait_when_full`` (as fast as possible: no deadline) the loop waits for the writer instead."""
        produced = self.produced
        while produced - self._consumed.value >= self.capacity:
            if not self.wait_when_full or self.proc is None or self.proc.poll() is not None:
                self.dropped += 1
                return 0
            time.sleep(0.0005)
        return self.rows_base + (produced % self.capacity) * self.row_bytes

    def commit(self) -> None:
        self.produced += 1
        self._produced.value = self.produced

    def event(self, step: int, t: float, kind: str, name: str = "", old="", new="", detail: str = "") -> None:
        """One event line for events.csv (never blocks: if the pipe is full, the event is counted lost)."""
        wall = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="microseconds")
        line = json.dumps([step, t, wall, kind, name, _plain(old), _plain(new), detail]) + "\n"
        try:
            os.write(self.pipe, line.encode())
        except (BlockingIOError, BrokenPipeError, OSError):
            self.events_lost += 1

    # --- end ----------------------------------------------------------------------------------------
    def close(self, summary: dict, timeout_s: float = 120.0) -> dict:
        """Flush everything, write the MAT file and summary.json; return the files written."""
        if self.proc is None:
            return {}
        summary = dict(summary, recorder={"rows": self.produced, "dropped_rows": self.dropped,
                                          "events_lost": self.events_lost})  # fmt: skip
        os.set_blocking(self.pipe, True)
        try:
            self.stdin.write(("END " + json.dumps(summary, default=_plain) + "\n").encode())
            self.stdin.close()
        except BrokenPipeError:
            pass
        code: int | str
        try:
            code = self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = "killed after a timeout"
        self.proc = None
        del self.header, self._produced, self._consumed, self.mem  # the mapping closes with its last view
        self.ring_path.unlink(missing_ok=True)
        path = self.out_dir / "summary.json"
        if code != 0 or not path.exists():  # the writer failed: say so where the user looks
            summary["recorder"]["error"] = f"the recording process ended with {code}; files may be incomplete"
            path.write_text(json.dumps(summary, indent=2, default=_plain))
            return {"summary": "summary.json"}
        return json.loads(path.read_text()).get("files", {})


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist() if v.size != 1 else float(v.reshape(-1)[0])
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


# --- reading a recording ------------------------------------------------------------------------------


def read_signals(out_dir: str | Path) -> dict[str, np.ndarray]:
    """signals.csv as ``{column: array}`` (for tests and scripts)."""
    path = Path(out_dir) / "signals.csv"
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [r for r in reader if len(r) == len(header)]
    data = np.array([[float(x) for x in r] for r in rows], dtype=float).reshape(len(rows), len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def read_events(out_dir: str | Path) -> list[dict]:
    with open(Path(out_dir) / "events.csv", newline="") as f:
        return list(csv.DictReader(f))


# --- the writer process ---------------------------------------------------------------------------------


def _mat_name(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", name.replace("[", "_").replace("]", "")).strip("_")
    s = re.sub(r"__+", "_", s)
    return s if s and s[0].isalpha() else f"s_{s}"


class _Writer:
    def __init__(self, ring: Path, out_dir: Path, mat: bool):
        self.out_dir = out_dir
        meta = json.loads((out_dir / "columns.json").read_text())
        self.names = meta["columns"]
        self.nint = meta["int_columns"]
        self.ncols = len(self.names)
        words = os.path.getsize(ring) // 8
        self.mem = np.memmap(ring, dtype=np.float64, mode="r+", shape=(words,))
        self.header = self.mem[:HEADER_WORDS].view(np.int64)
        self.capacity = int(self.header[3])
        self.rows = self.mem[HEADER_WORDS:].reshape(self.capacity, self.ncols)
        self.consumed = 0
        self.mat = mat
        self.csv = open(out_dir / "signals.csv", "w", buffering=1 << 20)
        self.csv.write(",".join(self.names) + "\n")
        self.csv.flush()
        self.raw = open(out_dir / ".signals.f64", "wb")
        self.events = open(out_dir / "events.csv", "w", newline="")
        self.events_csv = csv.writer(self.events)
        self.events_csv.writerow(EVENT_COLUMNS)
        self.events.flush()
        self.event_rows: list[list] = []

    def drain(self) -> None:
        produced = int(self.header[0])
        nint = self.nint
        while self.consumed < produced:
            start = self.consumed % self.capacity
            n = min(produced - self.consumed, self.capacity - start)
            block = np.array(self.rows[start : start + n])
            lines = [",".join([*map(str, map(int, r[:nint])), *map(repr, r[nint:])]) for r in block.tolist()]
            self.csv.write("\n".join(lines) + "\n")
            self.csv.flush()
            self.raw.write(block.tobytes())
            self.consumed += n
            self.header[1] = self.consumed

    def event(self, line: str) -> None:
        row = json.loads(line)
        self.event_rows.append(row)
        self.events_csv.writerow([json.dumps(v) if isinstance(v, list) else v for v in row])
        self.events.flush()

    def finish(self, summary: dict) -> None:
        self.drain()
        self.csv.close()
        self.raw.close()
        self.events.close()
        files = {"signals": "signals.csv", "events": "events.csv", "summary": "summary.json"}
        raw_path = self.out_dir / ".signals.f64"
        if self.mat:
            try:
                import scipy.io
            except ImportError:
                summary["mat"] = "recording.mat not written: scipy is not installed (pip install scipy)"
            else:
                data = np.fromfile(raw_path, dtype=np.float64).reshape(-1, self.ncols)
                content = {
                    "data": data,
                    "columns": np.array(self.names, dtype=object),
                    "telemetry": {
                        _mat_name(n): data[:, i] for i, n in enumerate(self.names[: len(TELEMETRY)])
                    },
                    "signals": {
                        _mat_name(n): data[:, i] for i, n in enumerate(self.names) if i >= len(TELEMETRY)
                    },
                    "events": {
                        c: np.array([_text(r[j]) for r in self.event_rows], dtype=object)
                        for j, c in enumerate(EVENT_COLUMNS)
                    },  # fmt: skip
                }
                scipy.io.savemat(
                    self.out_dir / "recording.mat", content, long_field_names=True, do_compression=True
                )
                files["mat"] = "recording.mat"
        raw_path.unlink(missing_ok=True)
        (self.out_dir / "columns.json").unlink(missing_ok=True)
        summary["files"] = files
        (self.out_dir / "summary.json").write_text(json.dumps(summary, indent=2))


def _text(v) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def writer_main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the loop's process ends the recording, not a signal
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    ring, out_dir = Path(argv[0]), Path(argv[1])
    w = _Writer(ring, out_dir, "--no-mat" not in argv)
    stdin = sys.stdin.buffer.raw if hasattr(sys.stdin.buffer, "raw") else sys.stdin.buffer
    pending = b""
    summary: dict = {"ended": "the runtime's process went away before the end of the run"}
    while True:
        ready, _, _ = select.select([stdin], [], [], 0.05)
        if ready:
            chunk = os.read(stdin.fileno(), 1 << 16)
            if not chunk:
                break
            pending += chunk
            *lines, pending = pending.split(b"\n")
            done = False
            for raw in lines:
                text = raw.decode()
                if text.startswith("END "):
                    summary = json.loads(text[4:])
                    done = True
                elif text:
                    w.event(text)
            if done:
                break
        w.drain()
    w.finish(summary)
    return 0


if __name__ == "__main__":
    sys.exit(writer_main(sys.argv[1:]))
