"""Atomic file writes, each registered in the manifest of its output directory.

Every file goes to a temporary name in its directory, then is renamed: readers see all of
it or nothing. Before that, :func:`register` lists it in the manifest of the output
directory it lies in, ``OUT/.armsync-manifest.json`` (:data:`MANIFEST`): the one record of
what armsync wrote there, which alone marks a directory as armsync's and is all that
``--force`` removes (:mod:`armsync.cli.outdir`). A name is listed before its file exists, so
a kill between the two leaves a listed name without its file, never a file of armsync's
unlisted. A write that finds no room (a full disk) raises
:class:`~armsync.errors.NoSpace`, naming the file.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path, PurePath
from typing import IO, Any

from armsync.errors import NoSpace, no_space

#: The manifest of an output directory: armsync's own fields, the state of the command
#: that writes there, and every entry it wrote.
MANIFEST = ".armsync-manifest.json"
#: The ``format`` field of a manifest, which marks it as armsync's.
MANIFEST_FORMAT = "armsync-outputs"
#: ``state`` of a manifest: running (being written, or killed), complete, interrupted
#: (Ctrl-C, SIGTERM), failed (an error: a full disk, a stopped worker, a bug).
STATES = ("running", "complete", "interrupted", "failed")
#: ``OUT/.armsync.lock``: the process id of the one command writing into ``OUT``.
LOCK = ".armsync.lock"

_guard = threading.Lock()
#: The directories this process has claimed: absolute path -> (owning pid, manifest).
_open: dict[str, tuple[int, dict[str, Any]]] = {}


@contextlib.contextmanager
def _room_for(what: object) -> Iterator[None]:
    """Turn a write that finds no room into :class:`NoSpace` naming ``what`` (its file)."""
    try:
        yield
    except OSError as exc:
        if no_space(exc):
            raise NoSpace(f"cannot write {what}: {exc.strerror}; what was written before "
                          "is kept") from None
        raise


def _write(path: Path, writer: Callable[[IO[bytes]], object]) -> Path:
    """:func:`write_atomic` without registering ``path`` (the manifest itself)."""
    with _room_for(path):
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


def write_atomic(path: Path, writer: Callable[[IO[bytes]], object]) -> Path:
    """Write ``path`` through ``writer(file)`` so that readers see all of it or nothing."""
    register(path)
    return _write(path, writer)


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
    for path in paths:
        register(path)
    tmps: list[Path] = []
    try:
        with _room_for(", ".join(map(str, paths))):
            for path in paths:
                path.parent.mkdir(parents=True, exist_ok=True)
                fd, name = tempfile.mkstemp(prefix=f".{path.stem}.",
                                            suffix=f".tmp{path.suffix}", dir=path.parent)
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


def plain_name(name: object) -> bool:
    """Whether ``name`` can be an entry of a manifest: one name in its directory."""
    return (isinstance(name, str) and name not in ("", ".", "..", MANIFEST)
            and PurePath(name).name == name)


def read_manifest(directory: Path) -> dict[str, Any] | None:
    """The manifest of ``directory``, or None if it has none that is armsync's.

    Its ``files`` keeps only plain names (:func:`plain_name`): a manifest never names
    anything outside its directory.
    """
    try:
        doc = json.loads((directory / MANIFEST).read_text("utf-8"))
    except (OSError, ValueError):
        return None
    if not (isinstance(doc, dict) and doc.get("format") == MANIFEST_FORMAT
            and isinstance(doc.get("armsync"), str) and isinstance(doc.get("files"), list)):
        return None
    doc["files"] = [n for n in doc["files"] if plain_name(n)]
    return doc


def _save(directory: str | Path, doc: dict[str, Any]) -> None:
    _write(Path(directory) / MANIFEST,
           lambda f: f.write((json.dumps(doc, indent=2) + "\n").encode("utf-8")))


def register(path: Path) -> None:
    """List ``path`` (a file or a directory) in the manifest of the directory it lies in.

    The one place every writer of outputs passes through: :func:`write_atomic` and
    :func:`render_atomic` call it before they write, and a writer that makes files
    otherwise (worker processes, a folder filled later) calls it first. Inside a
    directory this process has claimed (:func:`open_manifest`), the entry of that
    directory holding ``path`` is listed: a folder such as ``points/`` as a whole.
    Elsewhere, a file written beside a manifest that no command is writing (``armsync
    animate DIR`` adds to a run directory) is added to it. A forked worker of the
    claiming process lists nothing: its parent registers what it writes.
    """
    full = PurePath(os.path.abspath(path))
    with _guard:
        for directory, (pid, doc) in _open.items():
            if full == PurePath(directory):
                return
            if not full.is_relative_to(directory):
                continue
            name = full.relative_to(directory).parts[0]
            if pid == os.getpid() and plain_name(name) and name not in doc["files"]:
                doc["files"].append(name)
                _save(directory, doc)
            return
        parent = Path(full.parent)
        if plain_name(full.name) and not (parent / LOCK).exists():
            beside = read_manifest(parent) if (parent / MANIFEST).exists() else None
            if beside is not None and full.name not in beside["files"]:
                beside["files"].append(full.name)
                _save(parent, beside)


def _now_utc() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def open_manifest(directory: Path, doc: dict[str, Any]) -> None:
    """Write ``directory``'s manifest ``doc`` (state running) before any output of it.

    From here until :func:`close_manifest`, every write into ``directory`` by this process
    is listed in ``doc["files"]`` (:func:`register`).
    """
    doc = {"format": MANIFEST_FORMAT, **doc, "state": "running"}
    doc["files"] = [n for n in doc.get("files", []) if plain_name(n)]
    key = os.path.abspath(directory)
    with _guard:
        _save(key, doc)
        _open[key] = (os.getpid(), doc)


def close_manifest(directory: Path, state: str) -> dict[str, Any] | None:
    """Complete ``directory``'s manifest with its final ``state`` (:data:`STATES`), last.

    A manifest that lists nothing (nothing was written) is removed instead. Returns it
    (None if ``directory`` has no open manifest).
    """
    if state not in STATES:
        raise ValueError(f"state: expected one of {', '.join(STATES)}, got {state!r}")
    with _guard:
        key = os.path.abspath(directory)
        if key not in _open:
            return None
        _, doc = _open.pop(key)
        if not doc["files"]:
            (Path(key) / MANIFEST).unlink(missing_ok=True)
            return doc
        doc.update(state=state, finished_utc=_now_utc())
        _save(key, doc)
    return doc
