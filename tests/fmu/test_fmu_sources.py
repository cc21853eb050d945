"""sources/ rebuilds the binary on another machine: with fmpy.build (CMake, from the model
description's source list or buildDescription.xml) and with the FMU's own CMakeLists.txt; the
rebuilt binary exports only the FMI functions and gives bit-identical results."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from fmpy.build import build_platform_binary

from zerog_fmu.fmu.binary import ELF_LINKER_SYMBOLS, library_info
from zerog_fmu.fmu.codegen import fmi_function_names

from .fmu_harness import Instance, unpack
from .fmu_models import twostate_inputs
from .test_fmu_state import Driver

pytestmark = pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")


def trajectory(folder, n: int = 2000) -> np.ndarray:
    inst = Instance(folder)
    inst.init()
    d = Driver(inst)
    assert d.set_param("g", 1.25) == 0
    y = d.run(twostate_inputs(n))
    inst.free()
    return y


def binary_of(folder, fmi: int):
    return folder / "binaries" / ("linux64" if fmi == 2 else "x86_64-linux") / "twostate.so"


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("how", ["fmpy.build", "CMakeLists.txt"])
def test_rebuild_from_sources_gives_identical_results(build, unpacked, tmp_path, fmi, how):
    original = trajectory(unpacked("twostate", fmi))
    folder = unpack(build("twostate", fmi), tmp_path / "fmu")
    shutil.rmtree(folder / "binaries")
    (tmp_path / "build").mkdir()
    if how == "fmpy.build":
        build_platform_binary(folder, tmp_path / "build")
    else:
        for cmd in (
            ["cmake", "-S", folder / "sources", "-B", tmp_path / "build", "-DCMAKE_BUILD_TYPE=Release"],
            ["cmake", "--build", tmp_path / "build", "--target", "install"],
        ):
            subprocess.run([str(c) for c in cmd], check=True, capture_output=True)
    info = library_info(binary_of(folder, fmi))
    assert set(info.exports) - ELF_LINKER_SYMBOLS == set(fmi_function_names(fmi))
    assert np.array_equal(trajectory(folder), original)
