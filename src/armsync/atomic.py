"""Atomic file writes: a temporary file in the same directory, then a rename."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO


def write_atomic(path: Path, writer: Callable[[IO[bytes]], object]) -> Path:
    """Write ``path`` through ``writer(file)`` so that readers see all of it or nothing."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual mode
        with os.fdopen(fd, "wb") as f:
            writer(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: Path, text: str) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    return write_atomic(path, lambda f: f.write(text.encode("utf-8")))


def render_atomic(paths: Sequence[Path],
                  render: Callable[[list[Path]], object]) -> list[Path]:
    """Have ``render(tmps)`` write a file at each of ``tmps``, then move each onto its path.

    For writers that open their files themselves (Pillow, ffmpeg), possibly several at
    once: each temporary file lies in the directory of its path and ends with its suffix,
    from which such writers choose the format. Every file is complete before the first
    rename; each rename is atomic, and on an error no temporary file is left behind.
    """
    tmps: list[Path] = []
    try:
        for path in paths:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}",
                                        dir=path.parent)
            os.close(fd)
            tmps.append(Path(name))
        render(list(tmps))
        umask = os.umask(0)
        os.umask(umask)
        for tmp in tmps:
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual mode
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
        for tmp, path in zip(tmps, paths, strict=True):
            os.replace(tmp, path)
    except BaseException:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        raise
    return list(paths)
