"""Unit strings (``N m s/rad``, ``kg m^2``, ``deg/s``, ``MPa``) as FMI base units.

FMI's ``<BaseUnit>`` gives a unit's exponents of the SI base units (kg, m, s, A, K, mol, cd)
and rad, and a factor: value_SI = factor * value. Unknown symbols give no base unit; the unit
is then declared by name only, which FMI allows.
"""

from __future__ import annotations

import math
import re

BASES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _u(factor: float = 1.0, **exp: int) -> tuple[float, dict[str, int]]:
    return factor, exp


# symbol -> (factor, exponents)
SYMBOLS: dict[str, tuple[float, dict[str, int]]] = {
    "kg": _u(kg=1),
    "g": _u(1e-3, kg=1),
    "m": _u(m=1),
    "s": _u(s=1),
    "A": _u(A=1),
    "K": _u(K=1),
    "mol": _u(mol=1),
    "cd": _u(cd=1),
    "rad": _u(rad=1),
    "N": _u(kg=1, m=1, s=-2),
    "Nm": _u(kg=1, m=2, s=-2),
    "J": _u(kg=1, m=2, s=-2),
    "W": _u(kg=1, m=2, s=-3),
    "Pa": _u(kg=1, m=-1, s=-2),
    "bar": _u(1e5, kg=1, m=-1, s=-2),
    "Hz": _u(s=-1),
    "V": _u(kg=1, m=2, s=-3, A=-1),
    "deg": _u(math.pi / 180, rad=1),
    "rpm": _u(2 * math.pi / 60, rad=1, s=-1),
    "min": _u(60.0, s=1),
    "h": _u(3600.0, s=1),
    "L": _u(1e-3, m=3),
    "l": _u(1e-3, m=3),
    "1": _u(),
    "-": _u(),
}
PREFIXES = {"n": 1e-9, "u": 1e-6, "µ": 1e-6, "m": 1e-3, "c": 1e-2, "k": 1e3, "M": 1e6, "G": 1e9}
_TOKEN = re.compile(r"(?P<sym>[A-Za-zµ°]+|1|-)(?:\^?(?P<exp>[+-]?\d+))?")


def _symbol(sym: str) -> tuple[float, dict[str, int]] | None:
    if sym in SYMBOLS:
        return SYMBOLS[sym]
    if sym == "°":
        return SYMBOLS["deg"]
    if len(sym) > 1 and sym[0] in PREFIXES and sym[1:] in SYMBOLS and sym[1:] not in ("1", "-", "kg"):
        factor, exp = SYMBOLS[sym[1:]]
        return PREFIXES[sym[0]] * factor, exp
    return None


def base_unit(unit: str) -> tuple[float, dict[str, int]] | None:
    """(factor, exponents) of ``unit``, or None when a symbol is unknown."""
    factor, total = 1.0, dict.fromkeys(BASES, 0)
    parts = unit.strip().split("/")
    if not parts[0].strip():
        return None
    for i, part in enumerate(parts):
        sign = 1 if i == 0 else -1
        for token in re.split(r"[\s*·]+", part.strip().strip("()")):
            if not token:
                continue
            m = _TOKEN.fullmatch(token)
            found = _symbol(m.group("sym")) if m else None
            if m is None or found is None:
                return None
            power = sign * int(m.group("exp") or 1)
            factor *= found[0] ** power
            for k, e in found[1].items():
                total[k] += e * power
    return factor, {k: e for k, e in total.items() if e}
