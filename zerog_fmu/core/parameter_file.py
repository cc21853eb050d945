"""Parameter files: named parameter values for a run, written by one tool and read by another
(``zerog identify`` writes the Master's payload; ``zerog experiment --params`` reads it).

JSON (or YAML) with one required key::

    {"parameters": {"master.prototype_mass": 9.01, "master.prototype_com": [0.0, 0.0, 0.25], ...},
     "identification": {...}}

``parameters`` maps ``instance.variable`` (the FMU instance's name in the system, ``master`` for the
Master; in an experiment also ``plant.x`` and ``scenario.x``) to a number or a list of numbers
(row-major for matrices). Other top-level keys describe where the values come from and are
ignored by a reader. Errors name the file, line and column. Pure Python (no CasADi).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from zerog_fmu.core import yamlsrc
from zerog_fmu.core.diagnostics import Diagnostic, DiagramError, Location


def parameter_file(parameters: dict[str, Any], **about: Any) -> dict[str, Any]:
    """The file's content: ``parameters`` and, beside them, what describes them."""
    return {"parameters": dict(parameters), **about}


def is_parameter_file(data: Any) -> bool:
    """Whether a loaded file's content is a parameter file: the key "parameters" and none of a
    diagram's ("diagram", "blocks", "connections"), a system's, a console layout's or a campaign's."""
    others = {"diagram", "blocks", "connections", "system", "console", "campaign"}
    return isinstance(data, dict) and "parameters" in data and not others & set(data)


def read_parameter_file(path: str | Path) -> dict[str, Any]:
    """``parameters`` of a parameter file, checked: names ``a.b``, finite numbers or lists of them."""
    data = yamlsrc.load(path)
    where = Location(str(path), 1, 1)
    if not isinstance(data, yamlsrc.YMap) or "parameters" not in data:
        raise DiagramError(
            Diagnostic(
                getattr(data, "loc", where),
                'a parameter file is a map with the key "parameters"',
                'write {"parameters": {"master.prototype_mass": 9.0, ...}}',
            )
        )
    params = data["parameters"]
    if not isinstance(params, yamlsrc.YMap):
        raise DiagramError(Diagnostic(data.loc_of("parameters"), '"parameters" must map names to values'))
    errors = []
    out: dict[str, Any] = {}
    for name, value in params.items():
        if not isinstance(name, str) or "." not in name:
            errors.append(
                Diagnostic(params.key_loc(name), f"{name!r} is not instance.variable (e.g. master.K1)")
            )
            continue
        numbers = value if isinstance(value, list) else [value]
        if not numbers or not all(_finite(v) for v in numbers):
            errors.append(
                Diagnostic(
                    params.loc_of(name), f"{name}: give a finite number or a list of them, got {value!r}"
                )
            )
            continue
        out[name] = [float(v) for v in value] if isinstance(value, list) else float(value)
    if errors:
        raise DiagramError(errors)
    return out


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
