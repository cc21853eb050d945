"""An instance's end: closing an instance of a third-party FMU releases what its exporter keeps
for the process, so that nothing of it is left for the process's exit. PythonFMU keeps its
interpreter state in a C++ static that its own exit-time destructor resets after the static was
destroyed; its binary can never be unloaded, so that destructor always runs at exit: a write into
freed memory that killed a finished run now and then (``free(): corrupted unsorted chunks``,
seen once in CI). memcheck sees the access every time, so the test runs the process under it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

SCRIPT = """
from zerog_fmu.runtime.fmuinfo import read_fmu_info
from zerog_fmu.runtime.fmuslave import FmuSlave
info = read_fmu_info({fmu!r})
slaves = [FmuSlave(info, name) for name in ("p", "q")]
for slave in slaves:
    slave.initialize({{}})
for slave in slaves:
    slave.close()
"""


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind (memcheck)")
def test_a_process_that_ran_pythonfmu_instances_exits_without_touching_freed_memory(fmus, tmp_path):
    log = tmp_path / "memcheck.log"
    p = subprocess.run(
        [
            "valgrind",
            "--quiet",
            f"--log-file={log}",
            sys.executable,
            "-c",
            SCRIPT.format(fmu=str(fmus["typed2"])),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONMALLOC": "malloc"},
    )
    assert (p.returncode, p.stderr) == (0, "")
    # no memcheck report with a frame in the FMU's binary (ld.so's own false positives have none)
    report = log.read_text()
    assert "Typed2.so" not in report, report
