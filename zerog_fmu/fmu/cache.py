"""The FMU build cache: finished FMUs stored under a key of everything that goes into them.

The key hashes the model (``Model.digest()``: its source files and CasADi functions), the
metadata of its variables, the FMI version, the platforms and compilers, and the sources of this
package (generator and C layer), so an unchanged rebuild is a file copy. Compiled objects are
kept too (``obj/``, see ``toolchain.compile_library``). The cache lives in
``$ZEROG_CACHE``, else ``$XDG_CACHE_HOME/zerog-fmu``, else ``~/.cache/zerog-fmu``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

PACKAGE_DIR = Path(__file__).parent


def cache_dir() -> Path:
    if os.environ.get("ZEROG_CACHE"):
        return Path(os.environ["ZEROG_CACHE"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "zerog-fmu"


@functools.lru_cache(maxsize=1)
def generator_digest() -> str:
    """Hash of this package's Python and C sources: a change to either invalidates the cache."""
    h = hashlib.sha256()
    for path in sorted([*PACKAGE_DIR.glob("*.py"), *(PACKAGE_DIR / "c").iterdir()]):
        if path.is_file():
            h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def cache_key(parts: dict) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:32]


def _entry(key: str) -> Path:
    return cache_dir() / "fmu" / f"{key}.fmu"


def lookup(key: str) -> Path | None:
    path = _entry(key)
    return path if path.is_file() else None


def store(key: str, fmu: Path) -> Path:
    """Copy ``fmu`` into the cache (atomically: concurrent builds never see half a file)."""
    dest = _entry(key)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=dest.parent, suffix=".part")
    os.close(fd)
    shutil.copyfile(fmu, tmp)
    os.replace(tmp, dest)
    return dest
