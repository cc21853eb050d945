"""Check diagrams and system files; print every problem as file:line:col: error: message.

Exit status 0 when no file has an error (warnings do not fail), 1 otherwise.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from zerog_fmu import yamlsrc
from zerog_fmu.diagnostics import Diagnostics, DiagramError, Location


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("paths", nargs="+", metavar="PATH", help="diagram or system YAML files")
    parser.add_argument("--blocks", action="append", default=[], metavar="DIR", help="folder of user blocks")
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="print errors only, no warnings or summary"
    )


def check_file(path: str | Path) -> Diagnostics:
    """All problems of one diagram or system file (a system file has a top-level 'system:' key)."""
    try:
        data = yamlsrc.load(path)
    except DiagramError as e:
        diag = Diagnostics()
        diag.items.extend(e.diagnostics)
        return diag
    if isinstance(data, dict) and "system" in data:
        from zerog_fmu.runtime.system import check_system_file

        return check_system_file(path)
    from zerog_fmu.assemble import check_diagram

    diag, _ = check_diagram(path)
    return diag


def run(args: argparse.Namespace) -> int:
    from .simulate import load_block_folder

    for folder in args.blocks:
        try:
            load_block_folder(folder)
        except DiagramError as e:
            print(e)
            return 1
    n_err = 0
    for path in args.paths:
        if not Path(path).exists():
            print(f"{Location(path)}: error: file not found")
            n_err += 1
            continue
        diag = check_file(path)
        items = diag.errors if args.quiet else diag.items
        for d in sorted(items, key=lambda d: (d.where.file, d.where.line, d.where.col)):
            print(d)
        n_err += len(diag.errors)
        if not args.quiet and not diag.errors:
            print(f"{path}: ok" + (f" ({len(diag.warnings)} warning(s))" if diag.warnings else ""))
    return 1 if n_err else 0
