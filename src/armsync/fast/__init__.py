"""The compiled (numba) hot path: it composes and compiles the laws, it holds none.

numba's on-disk cache checks only the file that defines a compiled entry point, not the
laws it inlines from other modules. So that a changed law can never be served from a
stale cache, the cache lives in a directory named after a digest of the package's
sources: ``$NUMBA_CACHE_DIR`` if the user set it, else
``$XDG_CACHE_HOME/armsync/numba-<digest>`` (``~/.cache`` by default). A second process
loads the compiled code from there instead of compiling it again.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

_PACKAGE = Path(__file__).resolve().parents[1]


def source_digest() -> str:
    """Digest of every Python source of the package (names and contents)."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(path.relative_to(_PACKAGE).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where the compiled kernels of this version of the sources are kept."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "armsync" / f"numba-{source_digest()}"


if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = str(cache_dir())  # type: ignore[attr-defined]
