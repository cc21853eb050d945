"""Session fixtures: every test FMU is built once per session, into a session build cache."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from zerog_fmu.fmu import build_fmu

from .fmu_harness import unpack
from .fmu_models import MODELS


@pytest.fixture(scope="session")
def fmu_cache(tmp_path_factory) -> Path:
    """A private build cache for the session (ZEROG_CACHE)."""
    path = tmp_path_factory.mktemp("zerog-cache")
    old = os.environ.get("ZEROG_CACHE")
    os.environ["ZEROG_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("ZEROG_CACHE", None)
    else:
        os.environ["ZEROG_CACHE"] = old


@pytest.fixture(scope="session")
def build(fmu_cache, tmp_path_factory):
    """build(model_name, fmi, platforms=("linux64",)) -> path of the FMU, built once."""
    made: dict[tuple, Path] = {}

    def _build(name: str, fmi: int, platforms: tuple[str, ...] = ("linux64",)) -> Path:
        key = (name, fmi, tuple(platforms))
        if key not in made:
            out = tmp_path_factory.mktemp(f"{name}{fmi}") / f"{name}.fmu"
            build_fmu(MODELS[name](), out, fmi_version=fmi, platforms=platforms, progress=False)
            made[key] = out
        return made[key]

    return _build


@pytest.fixture(scope="session")
def unpacked(build, tmp_path_factory):
    """unpacked(model_name, fmi) -> folder of the extracted FMU."""
    made: dict[tuple, Path] = {}

    def _unpacked(name: str, fmi: int) -> Path:
        if (name, fmi) not in made:
            made[(name, fmi)] = unpack(build(name, fmi), tmp_path_factory.mktemp(f"{name}{fmi}-unzipped"))
        return made[(name, fmi)]

    return _unpacked
