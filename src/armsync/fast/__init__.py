"""The compiled (numba) hot path: it composes and compiles the laws, it holds none.

numba's on-disk cache checks only the file that defines a compiled entry point, not the
laws it inlines from other modules. So that a changed law can never be served from a
stale cache, the cache lives in a directory named after a digest of the package's
sources: ``$NUMBA_CACHE_DIR`` if the user set it, else
``$XDG_CACHE_HOME/armsync/numba-<digest>`` (``~/.cache`` by default). A second process
loads the compiled code from there instead of compiling it again.

A cold cache (a first run, or sources changed) compiles for a minute or two:
:func:`compile_notice` says so before, as numba starts a compile that its cache could not
serve (numba's ``numba:compile`` event comes only after a cache miss).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numba
from numba.core import event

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


#: Seconds the first compile of the kernels of one run took, per implementation and
#: engine: ``simulate`` of a short run with ``NUMBA_CACHE_DIR`` empty, on the project's
#: 2-core machine shared with other jobs (numba 0.68.1, Python 3.11; a quiet machine is
#: faster). ``"numba"``: the paper's two-link arms at 1 kHz with ideal sensors (sampled:
#: 28 s), noise 1e-4 (realistic: 65 s) and continuous (17 s); ``"numba-urdf"``: URDF arms
#: compiled end to end (:mod:`armsync.fast.urdf`; ur5-to-ur10 sampled 69 s and
#: continuous 45 s, so101-to-ur5 on the realistic MuJoCo engine 57 s, 2026-12-24);
#: ``"fused"``: ur5-to-ur10 on the fused path (127 s, the realistic engine assumed alike).
COMPILE_S: dict[tuple[str, str], float] = {
    ("numba", "sampled"): 28.0, ("numba", "realistic"): 65.0, ("numba", "continuous"): 17.0,
    ("numba-urdf", "sampled"): 69.0, ("numba-urdf", "realistic"): 57.0,
    ("numba-urdf", "continuous"): 45.0,
    ("fused", "sampled"): 127.0, ("fused", "realistic"): 127.0,
}
#: The figure for a backend and engine without one of their own.
DEFAULT_COMPILE_S = 60.0
#: What the notice says; ``{seconds}`` from :data:`COMPILE_S`.
NOTICE = "armsync: compiling the kernels for this arm pair (once, about {seconds:.0f} s)"


def compile_seconds(backend: str, engine: str) -> float:
    """About how long the first compile of a run on ``backend`` and ``engine`` takes [s].

    ``backend`` is :data:`COMPILE_S`'s key: ``"numba-urdf"`` for URDF arms compiled end
    to end (:func:`kernel_kind`).
    """
    return COMPILE_S.get((backend, engine), DEFAULT_COMPILE_S)


def kernel_kind(backend: str, two_link: bool) -> str:
    """The :data:`COMPILE_S` key of a backend: the compiled loop of URDF arms has its own."""
    return "numba-urdf" if backend == "numba" and not two_link else backend


class _Notice(event.Listener):
    """Calls ``write(text)`` as numba starts its first compile of armsync code, once."""

    def __init__(self, write: Callable[[str], None], seconds: float) -> None:
        self.write, self.seconds, self.said = write, seconds, False

    def on_start(self, ev: Any) -> None:
        module = getattr(ev.data["dispatcher"].py_func, "__module__", None) or ""
        if not self.said and module.startswith("armsync."):  # None: numba's own helpers
            self.said = True
            self.write(NOTICE.format(seconds=self.seconds))

    def on_end(self, ev: Any) -> None:
        pass


@contextlib.contextmanager
def compile_notice(write: Callable[[str], None], seconds: float) -> Iterator[None]:
    """Within: ``write(NOTICE)`` once, before numba compiles what its cache did not have.

    numba's ``numba:compile`` event starts only after its cache missed: nothing is
    written when every kernel loads from the cache. ``seconds``: the figure the notice
    gives (:func:`compile_seconds`).
    """
    listener = _Notice(write, seconds)
    event.register("numba:compile", listener)
    try:
        yield
    finally:
        event.unregister("numba:compile", listener)


def interruptible(fn: Callable[[], None], poll_s: float = 0.1) -> None:
    """``fn()`` in a daemon thread, the calling (main) thread waiting for it.

    LLVM optimizes a kernel in one long C call, during which the main thread cannot run a
    signal handler: a compile in the main thread ignores Ctrl-C and SIGTERM for as long as
    it lasts (a minute or two). Waiting here, the main thread takes the signal at once
    (``KeyboardInterrupt``); the compiling thread is left to die with the process. An
    exception of ``fn`` is raised here.
    """
    failed: list[BaseException] = []

    def target() -> None:
        try:
            fn()
        except BaseException as exc:  # handed to the waiting thread
            failed.append(exc)

    worker = threading.Thread(target=target, daemon=True, name="armsync-compile")
    worker.start()
    while worker.is_alive():
        worker.join(poll_s)
    if failed:
        raise failed[0]
