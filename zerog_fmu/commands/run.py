"""Run a system file on the fixed-step runtime: FMUs, the hardware I/O block, pacing, safety, recording."""

from __future__ import annotations

from zerog_fmu.runtime.cli import add_run_arguments as add_arguments
from zerog_fmu.runtime.cli import run_command as run

__all__ = ["add_arguments", "run"]
