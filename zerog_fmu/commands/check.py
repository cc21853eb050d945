"""Check diagrams, system files, console layouts, lab bundles, campaign and parameter files; print
every problem as file:line:col: error: message.

Exit status 0 when no file has an error (warnings do not fail), 1 otherwise. A check writes no
file: a system file's ``diagram:`` instances are checked as diagrams but not built, so what
depends on their FMUs' variables (connections, start values, parameter sets) is checked only
with ``--build``, which builds them in a temporary folder deleted afterwards. A bundle (``zerog
bundle``: its folder, zip or manifest.json) is checked file by file against its manifest's hashes,
then its system file with its FMUs.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

from zerog_fmu.commands.fmu_builder import diagram_builder
from zerog_fmu.commands.simulate import add_block_arguments, user_blocks
from zerog_fmu.core import yamlsrc
from zerog_fmu.core.diagnostics import Diagnostics, DiagramError, Location, closest
from zerog_fmu.core.parameter_file import is_parameter_file, read_parameter_file
from zerog_fmu.runtime.bundle import BundleError, is_bundle, load_bundle, verify
from zerog_fmu.runtime.console_layout import load_layout
from zerog_fmu.runtime.ssp import is_ssp
from zerog_fmu.runtime.system import check_system_file, is_system_file, parse_system_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "paths",
        nargs="+",
        metavar="PATH",
        help="diagram, system, console or campaign YAML files, parameter files, or lab bundles",
    )
    add_block_arguments(parser)
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="print errors only, no warnings or summary"
    )
    parser.add_argument(
        "--build",
        action="store_true",
        help="system files: build their diagram instances (in a temporary folder) to check everything",
    )


def check_console_file(path: str | Path, user_blocks: Any = None) -> Diagnostics:
    """A console layout (top-level 'console:'): its own structure, and every name it uses against
    the Master diagram it names (tunable parameters for switches and panels, inputs and outputs
    for scopes)."""
    from zerog_fmu.compiler.assemble import check_diagram  # the compiler extras: only for layouts

    diag = Diagnostics()
    try:
        layout = load_layout(path)
    except DiagramError as e:
        diag.items.extend(e.diagnostics)
        return diag
    if layout.master is None:
        return diag
    master_path = Path(path).resolve().parent / layout.master.name
    _, model = check_diagram(master_path, user_blocks=user_blocks)
    if model is None:
        diag.error(
            layout.master.loc,
            f"the Master diagram {layout.master.name!r} does not compile",
            f"zerog check {master_path}",
        )
        return diag
    tunable = {v.name for v in model.parameters if v.variability == "tunable"}
    signals = {v.name for v in (*model.inputs, *model.outputs)}
    names = [s.parameter for s in layout.switches] + [n for g in layout.groups for n in g.parameters]
    names += [
        type(layout.master)(k, m.locs.get(k, layout.master.loc)) for m in layout.modes for k in m.values
    ]
    fixed = {v.name for v in model.parameters} - tunable
    for named in names:
        if named.name in fixed:
            diag.error(
                named.loc,
                f"{named.name!r} is a fixed parameter of {model.name}: the console cannot change it",
                "declare it tunable: true in the Master, or drop it here",
            )
        elif named.name not in tunable:
            diag.error(
                named.loc,
                f"{named.name!r} is not a tunable parameter of {model.name}",
                closest(named.name, tunable),
            )
    for scope in layout.scopes:
        for named in scope.signals:
            if named.name.split("[")[0] not in signals:
                diag.error(
                    named.loc,
                    f"{named.name!r} is not an input or output of {model.name}",
                    closest(named.name, signals),
                )
    return diag


def check_bundle(path: str | Path) -> tuple[Diagnostics, str]:
    """A lab bundle: every file against the manifest's hashes, then its system file (all FMUs, so
    everything is checked); (the problems, a line saying what was verified)."""
    diags = Diagnostics()
    try:
        bundle = load_bundle(path)
    except BundleError as e:
        diags.error(Location(str(path)), str(e))
        return diags, ""
    try:
        for rel, why in verify(bundle):
            diags.error(
                Location(str(Path(path) / rel)),
                why,
                "rebuild the bundle with 'zerog bundle' on the development PC, or copy it again",
            )
        if not diags.errors:  # a changed file is not read any further
            diags.extend(check_system_file(bundle.system))
        return diags, f"bundle id {bundle.id[:16]}, {len(bundle.manifest.get('files', {}))} files verified"
    finally:
        bundle.close()


def check_file(path: str | Path, user_blocks: Any = None, build: bool = False) -> Diagnostics:
    """All problems of one diagram, system file (top-level 'system:'), console layout
    (top-level 'console:'), campaign file (top-level 'campaign:') or parameter file (only
    'parameters:' of instance.variable names); ``build``: build a system's
    diagram instances in a temporary folder; ``user_blocks`` (a ``UserBlocks``): which user blocks
    a diagram may import. An SSP package (``.ssp``) is checked as a system."""
    if is_ssp(path):
        return check_system(path, build, user_blocks)
    try:
        data = yamlsrc.load(path)
    except DiagramError as e:
        diag = Diagnostics()
        diag.items.extend(e.diagnostics)
        return diag
    if is_system_file(data):
        return check_system(path, build, user_blocks)
    if isinstance(data, dict) and "console" in data:
        return check_console_file(path, user_blocks)
    if is_parameter_file(data):
        return check_parameter_file(path)
    if isinstance(data, dict) and "campaign" in data:
        from zerog_fmu.campaign.check import check_campaign_file

        with tempfile.TemporaryDirectory(prefix="zerog-check-") as folder:  # a system's FMUs
            return check_campaign_file(path, diagram_builder(Path(folder)))
    from zerog_fmu.compiler.assemble import check_diagram  # the compiler extras: only for diagrams

    diag, _ = check_diagram(path, user_blocks=user_blocks)
    return diag


def check_parameter_file(path: str | Path) -> Diagnostics:
    """A parameter file (``zerog identify``, ``zerog tune``, diagrams/experiments/flexible.json): its
    names and values; whether the model has those names is checked when a run loads it."""
    diag = Diagnostics()
    try:
        read_parameter_file(path)
    except DiagramError as e:
        diag.items.extend(e.diagnostics)
    return diag


def check_system(path: str | Path, build: bool, user_blocks: Any = None) -> Diagnostics:
    """A system file; without ``build`` its diagram instances are checked as diagrams, not built."""
    if build:
        with tempfile.TemporaryDirectory(prefix="zerog-check-") as folder:
            return check_system_file(path, diagram_builder(Path(folder)))
    diags = check_system_file(path)
    for diagram in _diagrams_of(path):
        diags.extend(_check_diagram_if_possible(diagram, user_blocks))
    return diags


def _diagrams_of(path: str | Path) -> list[Path]:
    """The diagram files a system file names (its fmus and io.plant) that exist."""
    file = parse_system_file(path, Diagnostics())  # its problems are check_system_file's to report
    sources = [*file.fmus.values(), file.plant] if file is not None else []
    diagrams = [s.diagram.resolve() for s in sources if s is not None and s.diagram is not None]
    return [d for d in dict.fromkeys(diagrams) if d.is_file()]


def _check_diagram_if_possible(diagram: Path, user_blocks: Any) -> Diagnostics:
    """The compiler's check of a diagram a system names; nothing on a runtime-only install."""
    try:
        from zerog_fmu.compiler.assemble import check_diagram
    except ImportError:
        return Diagnostics()
    diag, _ = check_diagram(diagram, user_blocks=user_blocks)
    return diag


def _user_blocks_if_possible(args: argparse.Namespace) -> Any:
    """The user blocks the options allow; None on a runtime-only install (no diagram to check)."""
    try:
        return user_blocks(args)
    except ImportError:
        if args.blocks or args.allow_blocks:
            raise
        return None


def run(args: argparse.Namespace) -> int:
    blocks = _user_blocks_if_possible(args)
    n_err = 0
    for path in args.paths:
        if not Path(path).exists():
            print(f"{Location(path)}: error: file not found")
            n_err += 1
            continue
        note = ""
        if is_bundle(path):
            diag, note = check_bundle(path)
        else:
            diag = check_file(path, blocks, build=args.build)
        items = diag.errors if args.quiet else diag.items
        for d in sorted(items, key=lambda d: (d.where.file, d.where.line, d.where.col)):
            print(d)
        n_err += len(diag.errors)
        notes = [note] if note else []
        notes += [f"{len(diag.warnings)} warning(s)"] if diag.warnings else []
        if not args.quiet and not diag.errors:
            print(f"{path}: ok" + (f" ({'; '.join(notes)})" if notes else ""))
    return 1 if n_err else 0
