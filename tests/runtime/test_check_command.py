"""``zerog check SYSTEM`` writes nothing: diagram instances are checked as diagrams, not built, unless
``--build`` is given, which builds them in a temporary folder that is gone afterwards."""

from __future__ import annotations

import subprocess
import sys

import pytest

DIAGRAM = """\
diagram: twice
step: 1 ms
inputs: {u: 1}
outputs: {y: 1}
blocks:
  g: {type: Gain, params: {K: 2}}
connections:
  - u -> g.u
  - g.y -> y
"""
SYSTEM = """\
system: checked
step: 1 ms
fmus:
  src: {fmu: {counter2}}
  twice: {diagram: twice.yaml}
  gain: {fmu: {gain2}}
connections:
  - src.y -> twice.u
  - twice.y -> gain.u
"""


def check(*args) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "zerog_fmu.cli", "check", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def files(folder) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.fixture
def system(write_system, tmp_path):
    (tmp_path / "twice.yaml").write_text(DIAGRAM)
    return write_system(SYSTEM)


def test_check_builds_nothing_and_says_what_it_did_not_check(system, tmp_path):
    before = files(tmp_path)
    p = check(system)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "fmus.twice: the diagram twice.yaml is not built" in p.stdout and "zerog check --build" in p.stdout
    assert "error" not in p.stdout  # gain.u is driven by twice.y, whose FMU is not known yet
    assert files(tmp_path) == before  # no .zerog-cache, nothing else


def test_without_build_the_diagram_itself_is_still_checked(system, tmp_path):
    (tmp_path / "twice.yaml").write_text(DIAGRAM.replace("type: Gain", "type: Gian"))
    p = check(system)
    assert p.returncode == 1 and "twice.yaml:6:" in p.stdout and "Gian" in p.stdout, p.stdout


def test_build_checks_the_diagram_fmus_in_a_temporary_folder(system, tmp_path):
    before = files(tmp_path)
    p = check("--build", system)
    assert p.returncode == 0 and f"{system}: ok" in p.stdout and "not built" not in p.stdout, p.stdout
    system.write_text(system.read_text().replace("src.y -> twice.u", "src.y -> twice.v"))
    assert check(system).returncode == 0  # twice.v cannot be checked without the FMU
    p = check("--build", system)
    assert p.returncode == 1 and "system.yaml:8:14: error: twice has no variable 'v'" in p.stdout, (
        p.stdout + p.stderr
    )
    assert files(tmp_path) == before


def test_a_parameter_file_is_checked_as_one(tmp_path):
    good = tmp_path / "good.json"
    good.write_text('{"parameters": {"master.prototype_mass": 9.0, "master.prototype_com": [0, 0, 0.25]}}')
    p = check(good)
    assert p.returncode == 0 and f"{good}: ok" in p.stdout, p.stdout + p.stderr
    bad = tmp_path / "bad.json"
    bad.write_text('{"parameters": {"K1": 3, "master.x": "a"}}')
    p = check(bad)
    assert p.returncode == 1
    assert f"{bad}:1:17: error: 'K1' is not instance.variable" in p.stdout
    assert f"{bad}:1:38: error: master.x: give a finite number" in p.stdout
    assert "diagram" not in p.stdout  # not read as a diagram
