"""Tests of the FMU export (issue 3)."""
