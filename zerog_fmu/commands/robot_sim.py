"""Serve the robot's side of the UDP protocol (docs/protocol.md) with the plant FMU, for lab dry runs."""

from __future__ import annotations

from zerog_fmu.runtime.cli import add_robot_sim_arguments as add_arguments
from zerog_fmu.runtime.cli import robot_sim_command as run

__all__ = ["add_arguments", "run"]
