"""Signals and a cold compile (issue 29, "Nothing lost, nobody in", items 16-18).

- Ctrl-C in the first second (Python importing armsync) exits 130 with one line.
- A cold numba cache is announced before the compile, on stderr, before any progress;
  Ctrl-C or SIGTERM during that compile stops the command at once.
- No worker outlives its parent, even a parent killed by SIGKILL.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO

import psutil
import pytest

#: The start of the notice of a cold compile (:data:`armsync.fast.NOTICE`).
COMPILING = "armsync: compiling the kernels for this arm pair"


def _restore_sigint() -> None:  # a background job's children inherit SIGINT ignored
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _armsync(*argv: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "armsync", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_restore_sigint,
                            env={**os.environ, **(env or {})})


def _startup_s() -> float:
    """Seconds this interpreter takes to start (``site`` included) before it runs a line."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - t0


def test_ctrl_c_while_python_imports_armsync_exits_130_with_one_line(tmp_path: Path) -> None:
    """Item 17: a SIGINT in the first second printed a KeyboardInterrupt traceback."""
    start = _startup_s()
    for k, delay in enumerate((0.05, 0.15, 0.4)):
        proc = _armsync("run", "paper", "--out", str(tmp_path / f"run{k}"), "--quiet")
        time.sleep(start + delay)  # into the imports, after the interpreter's own start
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, (delay, err)
        assert "Traceback" not in err and err.count("\n") == 1, (delay, err)
        assert "interrupted" in err


class _Stderr:
    """The stderr lines of ``proc``, read by a thread as they come."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        assert proc.stderr is not None
        self.thread = threading.Thread(target=self._read, args=(proc.stderr,), daemon=True)
        self.thread.start()

    def _read(self, stream: IO[str]) -> None:
        for line in stream:
            self.lines.append(line)

    def wait_for(self, text: str, timeout: float) -> str:
        """The text so far, once a line holds ``text`` (or the time is up)."""
        deadline = time.monotonic() + timeout
        while not any(text in ln for ln in self.lines) and time.monotonic() < deadline \
                and self.thread.is_alive():
            time.sleep(0.05)
        return "".join(self.lines)

    def all(self) -> str:
        self.thread.join(timeout=30)
        return "".join(self.lines)


SMALL = ["compare", "paper", "--t-end", "6", "--seeds", "1", "--conditions", "ideal",
         "--sources", "oracle", "finite-difference"]


@pytest.mark.parametrize(("sig", "word"), [(signal.SIGINT, "interrupted"),
                                           (signal.SIGTERM, "terminated")])
def test_a_cold_compile_is_announced_and_a_signal_stops_it_at_once(
        tmp_path: Path, sig: int, word: str) -> None:
    """Items 16 and 18: compiling, compare ignored Ctrl-C and SIGTERM for over 60 s, silently."""
    proc = _armsync(*SMALL, "--workers", "2", "--out", str(tmp_path / "cmp"),
                    env={"NUMBA_CACHE_DIR": str(tmp_path / "empty-cache")})
    stderr = _Stderr(proc)
    try:
        err = stderr.wait_for(COMPILING, timeout=60)
        assert COMPILING in err, err  # said before the compile, on stderr
        assert err.splitlines()[0].startswith(COMPILING)  # no progress before it
        time.sleep(2.0)  # LLVM is compiling now (the sampled loop alone takes 13-28 s)
        assert proc.poll() is None
        children = psutil.Process(proc.pid).children(recursive=True)
        t0 = time.monotonic()
        proc.send_signal(sig)
        proc.wait(timeout=30)
        stopped_s = time.monotonic() - t0
    finally:
        proc.kill()
    rest = stderr.all()[len(err):]
    assert proc.returncode == 130 and stopped_s < 5.0, (stopped_s, rest)
    assert word in rest and "Traceback" not in rest
    assert children == []  # compiled in the parent, before any worker started


def test_a_warm_cache_says_nothing_of_compiling(tmp_path: Path) -> None:
    cache = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    first = _armsync(*SMALL, "--workers", "1", "--out", str(tmp_path / "a"), env=cache)
    _, err = first.communicate(timeout=600)
    assert first.returncode == 0 and err.count(COMPILING) == 1, err  # compiled once
    second = _armsync(*SMALL, "--workers", "2", "--out", str(tmp_path / "b"), env=cache)
    out, err = second.communicate(timeout=300)
    assert second.returncode == 0, err
    assert COMPILING not in err and "wrote" in out


SWEEP = """name = "slow"
base = "paper"
[overrides]
"simulation.mode" = "sampled"
"simulation.backend" = "numpy"
"simulation.t_end" = 300.0
[grid]
"virtual.L1" = [1.0, 2.0, 3.0, 4.0]
"""


@pytest.mark.parametrize("command", ["compare", "sweep"])
def test_no_worker_outlives_a_parent_killed_by_sigkill(tmp_path: Path, command: str) -> None:
    """Item 16: after SIGKILL of compare's parent, its workers went on (orphans)."""
    if command == "sweep":
        (tmp_path / "slow.toml").write_text(SWEEP)
        argv = ["sweep", str(tmp_path / "slow.toml")]
    else:  # the numpy backend: long runs, nothing to compile
        argv = ["compare", "paper", "--t-end", "300", "--seeds", "1", "--conditions", "ideal",
                "--sources", "oracle", "finite-difference", "--set",
                'simulation.backend="numpy"']
    proc = _armsync(*argv, "--workers", "2", "--quiet", "--out", str(tmp_path / "out"))
    workers: list[psutil.Process] = []
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            workers = [p for p in psutil.Process(proc.pid).children(recursive=True)
                       if p.cpu_times().user > 0.5]  # workers running their points
            if len(workers) >= 2:
                break
            time.sleep(0.2)
        assert len(workers) >= 2, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        _, alive = psutil.wait_procs(workers, timeout=5)
        assert alive == [], [p.pid for p in alive]
    finally:
        proc.kill()
        for p in workers:  # the orphans of a failed check
            if p.is_running():
                p.kill()
