"""What a shared library exports: the dynamic symbols of an ELF file, the export table of a PE DLL.

Used after each build to check that only FMI functions are exported (generated code stays
hidden), and by the tests to check a win64 build is a PE32+ DLL.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

# Symbols every linker adds to an ELF shared object.
ELF_LINKER_SYMBOLS = frozenset({"_init", "_fini", "_edata", "_end", "__bss_start"})


@dataclass(frozen=True)
class LibraryInfo:
    format: str  # "ELF64", "PE32+", "PE32"
    machine: str  # "x86_64", "aarch64", "i386", ...
    is_library: bool  # ELF ET_DYN / PE with the DLL flag
    exports: frozenset[str]


_ELF_MACHINES = {0x3E: "x86_64", 0xB7: "aarch64", 0x03: "i386"}
_PE_MACHINES = {0x8664: "x86_64", 0xAA64: "aarch64", 0x14C: "i386"}


def _cstr(data: bytes, offset: int) -> str:
    end = data.index(b"\0", offset)
    return data[offset:end].decode("utf-8", "replace")


def _elf(data: bytes) -> LibraryInfo:
    if data[4] != 2 or data[5] != 1:
        raise ValueError("only 64-bit little-endian ELF files are read")
    e_type, e_machine = struct.unpack_from("<HH", data, 16)
    e_shoff = struct.unpack_from("<Q", data, 40)[0]
    e_shentsize, e_shnum = struct.unpack_from("<HH", data, 58)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, e_shoff + i * e_shentsize) for i in range(e_shnum)]
    exports = set()
    for _name, sh_type, _flags, _addr, offset, size, link, _info, _align, entsize in sections:
        if sh_type != 11:  # SHT_DYNSYM
            continue
        strtab = sections[link][4]
        for j in range(1, size // entsize):
            st_name, st_info, st_other, st_shndx = struct.unpack_from("<IBBH", data, offset + j * entsize)
            binding, visibility = st_info >> 4, st_other & 3
            if st_shndx != 0 and binding in (1, 2) and visibility == 0:  # defined, global/weak, default
                exports.add(_cstr(data, strtab + st_name))
    return LibraryInfo("ELF64", _ELF_MACHINES.get(e_machine, hex(e_machine)), e_type == 3, frozenset(exports))


def _pe(data: bytes) -> LibraryInfo:
    pe = struct.unpack_from("<I", data, 0x3C)[0]
    if data[pe : pe + 4] != b"PE\0\0":
        raise ValueError("no PE signature")
    machine, nsections = struct.unpack_from("<HH", data, pe + 4)
    opt_size, characteristics = struct.unpack_from("<HH", data, pe + 20)
    opt = pe + 24
    magic = struct.unpack_from("<H", data, opt)[0]
    fmt = {0x20B: "PE32+", 0x10B: "PE32"}.get(magic, hex(magic))
    export_rva = struct.unpack_from("<I", data, opt + (112 if magic == 0x20B else 96))[0]
    sections = [struct.unpack_from("<8sIIII", data, opt + opt_size + 40 * i) for i in range(nsections)]

    def offset(rva: int) -> int:
        for _name, vsize, vaddr, rawsize, rawptr in sections:
            if vaddr <= rva < vaddr + max(vsize, rawsize):
                return rva - vaddr + rawptr
        raise ValueError(f"RVA {rva:#x} is in no section")

    exports = set()
    if export_rva:
        d = offset(export_rva)
        nnames = struct.unpack_from("<I", data, d + 24)[0]  # NumberOfNames
        table = offset(struct.unpack_from("<I", data, d + 32)[0])  # AddressOfNames
        for i in range(nnames):
            exports.add(_cstr(data, offset(struct.unpack_from("<I", data, table + 4 * i)[0])))
    return LibraryInfo(
        fmt, _PE_MACHINES.get(machine, hex(machine)), bool(characteristics & 0x2000), frozenset(exports)
    )


def library_info(path: str | Path) -> LibraryInfo:
    """Format, machine and exported symbols of a shared library (ELF or PE)."""
    data = Path(path).read_bytes()
    if data[:4] == b"\x7fELF":
        return _elf(data)
    if data[:2] == b"MZ":
        return _pe(data)
    raise ValueError(f"{path} is neither an ELF nor a PE file")
