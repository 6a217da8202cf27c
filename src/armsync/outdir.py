"""The output directory of a command: checked before the run, one writer at a time.

The policy, predictable from the command line:

- ``--out`` must be a new directory, an empty one, or (``armsync sweep`` only) the
  directory of the same sweep, which is then resumed.
- A directory holding the outputs of an earlier armsync command (it has ``command.json``
  or ``sweep.json``) is refused, naming that command, unless ``--force``: its contents
  are then removed as a whole before the new run starts, so no file of the old run is
  left beside the new (a sweep with ``--force`` starts again instead of resuming).
- A directory holding anything armsync did not write is refused, even with ``--force``.
- One writer at a time: ``OUT/.armsync.lock`` holds the writer's process id; a second
  command on the same directory is refused while that process lives.

Every refusal is an :class:`~armsync.errors.InputError` (exit status 2), raised before
any simulation runs.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from armsync.errors import InputError

LOCK = ".armsync.lock"
#: Files that mark a directory written by armsync (every command's record; a sweep's).
MARKERS = {"command.json", "sweep.json"}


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
            raise InputError(f"--out: cannot write into {out}: {exc.strerror}") from None
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()}\n")
        return lock
    raise InputError(f"--out: cannot lock {out}")


def _earlier_command(out: Path) -> str:
    import json

    try:
        return str(json.loads((out / "command.json").read_text()).get("command", "?"))
    except (OSError, ValueError, AttributeError):
        return "an earlier armsync command"


@contextlib.contextmanager
def claimed(out: Path, *, force: bool = False, resumable: str | None = None
            ) -> Iterator[Path]:
    """Check and lock ``out`` for one command; the lock is released at the end.

    ``resumable``: the name of a file (``sweep.json``) whose presence marks the
    directory of a resumable command of the same kind.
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
        entries = sorted(p.name for p in out.iterdir() if p.name != LOCK)
        resume = bool(resumable) and (out / str(resumable)).is_file() and not force
        if entries and not resume:
            if not MARKERS & set(entries):
                raise InputError(f"--out: {out} is not empty and holds files armsync did not "
                                 f"write ({', '.join(entries[:3])}); choose a new or empty "
                                 "directory")
            if not force:
                raise InputError(f"--out: {out} holds the outputs of `{_earlier_command(out)}`;"
                                 " use --force to replace them, or another directory")
            for name in entries:
                path = out / name
                shutil.rmtree(path) if path.is_dir() and not path.is_symlink() \
                    else path.unlink()
        yield out
    finally:
        lock.unlink(missing_ok=True)
        if created and not any(out.iterdir()):
            out.rmdir()  # refused or failed before writing anything: leave no trace


def record_command(out: Path, argv: list[str], started: float, status: int) -> None:
    """Write ``OUT/command.json``: the command line, directory, times, exit status."""
    import datetime
    import json
    import platform
    import shlex
    import time
    from importlib.metadata import version

    from armsync.atomic import write_text_atomic

    doc = {"command": shlex.join(["armsync", *argv]), "argv": ["armsync", *argv],
           "cwd": os.getcwd(),
           "started_utc": datetime.datetime.fromtimestamp(started, datetime.UTC).isoformat(
               timespec="seconds"),
           "wall_time_s": round(time.time() - started, 3), "exit_status": status,
           "armsync": version("armsync"), "python": platform.python_version()}
    write_text_atomic(out / "command.json", json.dumps(doc, indent=2) + "\n")
