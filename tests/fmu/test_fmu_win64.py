"""A win64 build (zig cc, cross-compiled on Linux) yields a PE32+ x86-64 DLL that exports the FMI
functions and nothing else, next to a working linux64 binary in the same FMU."""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile

import pytest
from fmpy.validation import validate_fmu

from zerog_fmu.fmu.binary import library_info
from zerog_fmu.fmu.codegen import fmi_function_names
from zerog_fmu.fmu.toolchain import zig_available

from .fmu_harness import Instance, unpack

pytestmark = pytest.mark.skipif(
    not zig_available(),
    reason="the ziglang package (python -m ziglang cc) is not importable: no win64 compiler",
)


def objdump_exports(dll) -> set[str] | None:
    """The DLL's export names as binutils' objdump lists them (an independent PE reader)."""
    if shutil.which("objdump") is None:
        return None
    text = subprocess.run(["objdump", "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    table = text.split("[Ordinal/Name Pointer] Table", 1)[1]
    return set(re.findall(r"^\s+\[\s*\d+\]\s+(\S+)$", table, flags=re.M))


@pytest.mark.parametrize(
    "fmi, platforms, folder",
    [(2, ("linux64", "win64"), "win64"), (3, ("win64",), "x86_64-windows")],
)
def test_win64_dll_exports_the_fmi_functions(build, tmp_path, fmi, platforms, folder):
    path = build("twostate", fmi, platforms)
    assert validate_fmu(str(path)) == []
    root = unpack(path, tmp_path / "fmu")
    dll = root / "binaries" / folder / "twostate.dll"
    info = library_info(dll)
    assert (info.format, info.machine, info.is_library) == ("PE32+", "x86_64", True)
    assert set(info.exports) == set(fmi_function_names(fmi))
    listed = objdump_exports(dll)
    if listed is not None:
        assert listed == set(info.exports)
    if "linux64" in platforms:  # the Linux binary of the same FMU still runs
        inst = Instance(root)
        inst.init()
        assert inst.step(0.0, 1e-3) == 0
        inst.free()
    else:
        with zipfile.ZipFile(path) as zf:
            assert not any(n.startswith("binaries/x86_64-linux") for n in zf.namelist())
