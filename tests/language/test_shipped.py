"""`zerog check` passes on every file that ships in diagrams/ (diagrams, system files, console)."""

from __future__ import annotations

from pathlib import Path

import pytest

from zerog_fmu.commands.check import check_file

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"


@pytest.mark.parametrize(
    "path", sorted(DIAGRAMS.rglob("*.yaml")), ids=lambda p: p.relative_to(DIAGRAMS).as_posix()
)
def test_shipped_file_checks_clean(path):
    diag = check_file(path)
    assert [str(d) for d in diag.errors] == []
