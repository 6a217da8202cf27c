"""The output directory of a command: checked before the run, one writer at a time.

The policy, predictable from the command line:

- ``--out`` must be a new directory, an empty one, or the directory of the same
  resumable command (``armsync sweep``, ``armsync compare``: its record is listed in the
  manifest), which is then resumed.
- What marks a directory as armsync's is its manifest, ``OUT/.armsync-manifest.json``
  (:mod:`armsync.atomic`): written before any output (state ``running``), listing every
  entry armsync writes there as it writes it, completed last (``complete``,
  ``interrupted`` or ``failed``). A ``command.json`` or ``sweep.json`` alone marks
  nothing.
- A directory with a manifest that lists files still there is refused, naming the
  command, unless ``--force``: then exactly the entries the manifest lists (and the
  temporary files of their writes cut short) are removed, and anything else is kept and
  named in one line. A manifest whose files are all gone (a command killed before its
  first output) is taken over without ``--force``.
- A directory holding anything armsync did not write, with no manifest, is refused, even
  with ``--force``. One written by an armsync from before the manifest (its
  ``command.json`` or ``sweep.json`` has armsync's own fields) is refused too, saying how
  to clean it by hand; a sweep there still resumes.
- One writer at a time: ``OUT/.armsync.lock`` holds the writer's process id; a second
  command on the same directory is refused while that process lives.

Every refusal is an :class:`~armsync.errors.InputError` (exit status 2), raised before
any simulation runs.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import re
import shlex
import shutil
import sys
import time
from collections.abc import Iterator, Sequence
from importlib.metadata import version
from pathlib import Path
from typing import Any

from armsync.atomic import (
    LOCK,
    MANIFEST,
    close_manifest,
    open_manifest,
    read_manifest,
    write_text_atomic,
)
from armsync.errors import InputError, NoSpace, no_space

__all__ = ["LOCK", "MANIFEST", "RESUMABLE", "claimed", "record_command"]

#: The commands that resume in their own ``--out``, and the record each writes there
#: first (:func:`claimed`'s ``resumable``; the command checks that it is its own).
RESUMABLE = {"sweep": "sweep.json", "compare": "compare.json"}

#: The temporary file of an atomic write of ``NAME`` cut short by a kill (``mkstemp``'s
#: 8 characters): ``.NAME.xxxxxxxx.tmp``, or ``.STEM.xxxxxxxx.tmp.SUFFIX`` for a renderer.
_TMP = re.compile(r"\.(?P<stem>.+)\.[a-z0-9_]{8}\.tmp(?P<suffix>\.[^.]+)?")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _take_lock(out: Path) -> Path:
    lock = out / LOCK
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid() and _alive(pid):
                raise InputError(f"--out: {out} is being written by process {pid} "
                                 f"(remove {lock} if that is not an armsync command)") from None
            lock.unlink(missing_ok=True)  # a stale lock of a process that is gone
            continue
        except OSError as exc:
            if no_space(exc):
                raise NoSpace(f"cannot write {lock}: {exc.strerror}") from None
            raise InputError(f"--out: cannot write into {out}: {exc.strerror}") from None
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()}\n")
        return lock
    raise InputError(f"--out: cannot lock {out}")


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text("utf-8"))
    except (OSError, ValueError):
        return None


def _older_armsync(out: Path) -> str | None:
    """The command that wrote ``out`` if an armsync from before the manifest did, else None.

    Recognized by armsync's own fields: ``command.json`` with ``argv`` starting with
    ``armsync`` and the ``armsync`` version; or ``sweep.json`` with a sweep's name, digest
    and number of points.
    """
    doc = _json(out / "command.json")
    if (isinstance(doc, dict) and isinstance(doc.get("argv"), list) and doc["argv"][:1]
            == ["armsync"] and isinstance(doc.get("armsync"), str)):
        return str(doc.get("command") or shlex.join(map(str, doc["argv"])))
    doc = _json(out / "sweep.json")
    if isinstance(doc, dict) and {"name", "digest", "points"} <= set(doc):
        return f"an armsync sweep ({doc['name']})"
    return None


def _debris(name: str, own: set[str]) -> bool:
    """Whether ``name`` is the temporary file of a write of one of ``own`` cut short."""
    m = _TMP.fullmatch(name)
    return m is not None and (m["stem"] in own or m["stem"] + (m["suffix"] or "") in own)


def _names(names: Sequence[str]) -> str:
    return ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def _prepare(out: Path, force: bool, resumable: str | None) -> list[str]:
    """Check ``out`` (locked) and clear what ``--force`` replaces; the entries to keep.

    Returns the manifest entries that stay armsync's: those of a resumed command, else
    none.
    """
    entries = sorted(p.name for p in out.iterdir() if p.name != LOCK)
    manifest = read_manifest(out)
    own = set(manifest["files"]) if manifest else set()
    if (resumable and not force and (out / resumable).is_file()
            and (resumable in own or manifest is None and _older_armsync(out))):
        return sorted(own | {resumable})  # the same command resumes
    if not entries:
        return []
    if manifest is None:
        older = _older_armsync(out)
        if older is None:
            raise InputError(f"--out: {out} is not empty and holds files armsync did not "
                             f"write ({_names(entries)}); choose a new or empty directory")
        if not force:
            raise InputError(f"--out: {out} holds the outputs of `{older}`; use --force to "
                             "replace them, or another directory")
        raise InputError(f"--out: {out} holds the outputs of `{older}`, written by an armsync "
                         f"without a manifest ({MANIFEST}), so --force cannot tell its files "
                         "from yours: remove its files by hand (or the directory: rm -r "
                         f"{shlex.quote(str(out))}), or choose another directory")
    theirs = [n for n in entries if n == MANIFEST or n in own or _debris(n, own | {MANIFEST})]
    foreign = [n for n in entries if n not in theirs]
    outputs = [n for n in theirs if n in own]
    command = f"`{manifest.get('command', 'armsync')}`"
    if manifest.get("state") != "complete":
        command += f" (state {manifest.get('state')}: it did not finish)"
    if not force and outputs:
        raise InputError(f"--out: {out} holds the outputs of {command}; use --force to "
                         "replace them, or another directory")
    if not force and foreign:
        raise InputError(f"--out: {out} holds files armsync did not write "
                         f"({_names(foreign)}) beside the manifest of {command}; use --force "
                         "to write beside them, or another directory")
    for name in theirs:
        _remove(out / name)
    if foreign:
        print(f"armsync: --force removed the outputs of {command} from {out} and kept "
              f"{len(foreign)} {'entry' if len(foreign) == 1 else 'entries'} armsync did "
              f"not write: {_names(foreign)}", file=sys.stderr)
    return []


def _command_fields(argv: Sequence[str], started: float) -> dict[str, Any]:
    """What made a directory: the command line, where and when it started, armsync's version."""
    return {"command": shlex.join(["armsync", *argv]), "argv": ["armsync", *argv],
            "cwd": os.getcwd(),
            "started_utc": datetime.datetime.fromtimestamp(started, datetime.UTC).isoformat(
                timespec="seconds"),
            "armsync": version("armsync")}


@contextlib.contextmanager
def claimed(out: Path, *, force: bool = False, resumable: str | None = None,
            argv: Sequence[str] = (), started: float | None = None) -> Iterator[Path]:
    """Check and lock ``out`` for one command, its manifest written first and completed last.

    ``resumable``: the name of the record (``sweep.json``, ``compare.json``) a resumable
    command writes first into its directory. Where the manifest lists it, the directory
    is resumed as it is, not refused (the command checks that the record is its own);
    ``--force`` starts again. ``argv`` (the arguments after ``armsync``) and ``started``
    (a ``time.time()``) go into the manifest. The state it ends with: ``complete``,
    ``interrupted`` (``KeyboardInterrupt``, SIGTERM) or ``failed`` (any other error); a
    command that wrote nothing leaves no manifest, and no directory it created. A
    write that finds no room, wherever it happens, is a :class:`NoSpace` (exit status 3).
    """
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} is a file, not a directory")
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create {out}: {exc.strerror}") from None
    lock = _take_lock(out)
    try:
        files = _prepare(out, force, resumable)
        state = "failed"
        try:
            open_manifest(out, {**_command_fields(argv, time.time() if started is None
                                                  else started), "files": files})
            yield out
            state = "complete"
        except KeyboardInterrupt:
            state = "interrupted"
            raise
        except OSError as exc:  # a full disk met outside armsync.atomic (a cache, a lock)
            if no_space(exc):
                raise NoSpace(f"{exc}; what was written before is kept") from None
            raise
        finally:
            with contextlib.suppress(OSError, NoSpace):  # a full disk: it says "running"
                close_manifest(out, state)
    finally:
        lock.unlink(missing_ok=True)
        if created and not any(out.iterdir()):
            out.rmdir()  # refused or failed before writing anything: leave no trace


def record_command(out: Path, argv: list[str], started: float, status: int) -> None:
    """Write ``OUT/command.json``: the command line, directory, times, exit status."""
    import platform

    doc = {**_command_fields(argv, started), "wall_time_s": round(time.time() - started, 3),
           "exit_status": status, "python": platform.python_version()}
    order = ("command", "argv", "cwd", "started_utc", "wall_time_s", "exit_status", "armsync",
             "python")
    write_text_atomic(out / "command.json",
                      json.dumps({k: doc[k] for k in order}, indent=2) + "\n")

