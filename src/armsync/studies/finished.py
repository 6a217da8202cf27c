"""The finished runs of a command, one file each, so that the same command resumes.

``armsync compare`` writes each run's row to ``OUT/runs/NNNNN.json`` (atomically) as it
finishes, and its record ``OUT/compare.json`` names what it runs: a digest of the
scenario and of the list of jobs. Run again on the same ``--out``, the same command finds
its record, keeps every run whose file is readable and holds the same job, and runs only
the others (a Ctrl-C, a SIGTERM or a kill loses the runs in flight, nothing else). A
directory whose record is another command's is refused; ``--force`` starts again.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from armsync.atomic import write_text_atomic
from armsync.errors import InputError

#: The folder of the finished runs in ``OUT``.
RUNS = "runs"


def digest_of(spec: Any) -> str:
    """A short digest of a JSON-able ``spec`` (what a command runs)."""
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()
                          ).hexdigest()[:16]


class FinishedRuns:
    """The runs of ``jobs`` already finished in ``out``, and the place of the next ones.

    ``record`` (such as ``compare.json``) is written with the digest of ``spec`` and
    ``jobs`` (JSON-able keys, one per run, in order); :attr:`done` maps a job's index to
    its row. Raises :class:`InputError` when ``out`` holds the record of another command.
    """

    def __init__(self, out: Path, record: str, spec: Any, jobs: Sequence[Any]) -> None:
        self.folder = out / RUNS
        self.jobs = [json.loads(json.dumps(job)) for job in jobs]  # as a file gives them back
        digest = digest_of([spec, self.jobs])
        path = out / record
        if path.exists():
            try:
                old = json.loads(path.read_text("utf-8"))
                assert isinstance(old, dict)
            except (OSError, ValueError, AssertionError):
                raise InputError(f"--out: {path} is not a readable record of armsync; use "
                                 "--force to start again") from None
            if old.get("digest") != digest:
                raise InputError(f"--out: {out} holds the runs of another {record[:-5]} "
                                 "(another scenario, options or version); use --force to "
                                 "start again, or a new directory")
        self.folder.mkdir(parents=True, exist_ok=True)
        if not path.exists():
            write_text_atomic(path, json.dumps({"digest": digest, "runs": len(self.jobs)},
                                               indent=2) + "\n")
        for debris in self.folder.glob(".*.tmp"):  # a write cut short by a kill
            debris.unlink(missing_ok=True)
        self.done: dict[int, dict[str, Any]] = {}
        for i, job in enumerate(self.jobs):
            row = self._read(i, job)
            if row is not None:
                self.done[i] = row

    def _path(self, index: int) -> Path:
        return self.folder / f"{index:05d}.json"

    def _read(self, index: int, job: Any) -> dict[str, Any] | None:
        """The row of run ``index`` if its file is readable and holds ``job``, else None."""
        path = self._path(index)
        try:
            doc = json.loads(path.read_text("utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            path.unlink(missing_ok=True)  # corrupt: run again
            return None
        ok = isinstance(doc, dict) and doc.get("job") == job and isinstance(doc.get("row"), dict)
        return doc["row"] if ok else None

    def add(self, index: int, row: dict[str, Any]) -> None:
        """Keep the row of run ``index``, just finished."""
        self.done[index] = row
        write_text_atomic(self._path(index), json.dumps(
            {"index": index, "job": self.jobs[index], "row": row}) + "\n")
