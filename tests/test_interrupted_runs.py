"""Ctrl-C or SIGTERM during `armsync run` keeps the run up to there (issue 17).

The command exits 130 without a traceback, and the directory holds the samples recorded
before the signal, with status "interrupted", readable by armsync.load_result.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from armsync import load_result
from tests.waiting import Lines

#: The simulated time the run has recorded when the signal is sent [s].
READY_T_S = 1.0
#: What the watched run prints on stderr then.
READY = "test: the run has recorded its sample at t = 1 s"
#: ``python -m armsync`` whose sampled run says when it has recorded its sample at
#: READY_T_S: the Python loop reports no progress before its end, so a thread watches the
#: rows it fills (written whole, ``tau`` last: armsync.loop.state.recorded).
WATCHED_RUN = f"""
import inspect, sys, threading, time
import numpy as np
import armsync.engines.sampled as engine

python_loop = engine.python_loop

def watched(backend):
    loop = python_loop(backend)

    def sampled_loop(*args):
        given = inspect.signature(loop.sampled_loop).bind(*args).arguments
        out, k = given["out"], int(np.searchsorted(given["times"], {READY_T_S}))

        def watch():
            while not np.isfinite(out[k, -1, 0]):
                time.sleep(0.005)
            print({READY!r}, file=sys.stderr, flush=True)

        threading.Thread(target=watch, daemon=True).start()
        return loop.sampled_loop(*args)

    return loop._replace(sampled_loop=sampled_loop)

engine.python_loop = watched
from armsync.entry import main
sys.exit(main())
"""


def _restore_sigint() -> None:  # a background job's children inherit SIGINT ignored
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt(out: Path, sig: int, *options: str) -> tuple[int, str]:
    proc = subprocess.Popen([sys.executable, "-c", WATCHED_RUN, "run", "paper", "--out",
                             str(out), "--quiet", *options], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_restore_sigint)
    assert proc.stderr is not None
    err = Lines(proc.stderr)
    err.wait_for(READY, f"the run's sample at t = {READY_T_S} s")
    assert proc.poll() is None, "the run ended before the signal"
    proc.send_signal(sig)
    proc.wait(timeout=120)
    return proc.returncode, err.text()


@pytest.mark.parametrize(("sig", "options", "word"), [
    (signal.SIGINT, ("--mode", "sampled", "--set", "simulation.backend=numpy"), "interrupted"),
    (signal.SIGTERM, ("--mode", "sampled", "--set", "simulation.backend=numpy"), "terminated"),
])
def test_a_signal_mid_run_keeps_the_run_up_to_there(
        tmp_path: Path, sig: int, options: tuple[str, ...], word: str) -> None:
    out = tmp_path / "run"
    rc, err = _interrupt(out, sig, "--t-end", "200", *options)
    assert rc == 130, err
    assert word in err and "Traceback" not in err and "internal error" not in err
    assert "the run up to there is in" in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted"
    result = load_result(out)
    assert result.status == "interrupted"
    assert READY_T_S - 1e-9 <= result.t_end_s < 200.0  # the sample seen, or later
    np.testing.assert_allclose(np.diff(result.t), 1e-3, rtol=1e-6)  # every sample up to there
    assert np.all(np.isfinite(result["tau"])) and np.all(np.isfinite(result["x"]))
    assert (out / "figure2.png").stat().st_size > 0


def _stop_at(t_stop: float) -> object:
    def progress(t: float) -> None:
        if t >= t_stop:
            raise KeyboardInterrupt
    return progress


@pytest.mark.parametrize(("mode", "kept_s"), [("continuous", 5.0), ("realistic", 6.0)])
def test_an_interrupt_in_each_engine_keeps_what_it_recorded(mode: str, kept_s: float) -> None:
    from armsync.config.files import from_dict, resolve
    from armsync.engines.simulator import simulate
    from armsync.errors import Interrupted

    raw = resolve("paper" if mode == "continuous" else "paper-realistic")
    if mode == "realistic":  # the loop that calls progress as it goes: the numpy backend
        raw["simulation"]["backend"] = "numpy"
    sc = from_dict(raw)
    with pytest.raises(Interrupted) as caught:
        simulate(sc, _stop_at(6.0))  # type: ignore[arg-type]
    result = caught.value.result
    assert isinstance(caught.value.cause, KeyboardInterrupt)
    assert result.status == "interrupted" and result.failure is None
    # continuous: the path segments finished ([0, 5] s); realistic: every sample until 6 s
    assert result.t_end_s == pytest.approx(kept_s, abs=0.02)
    assert np.all(np.isfinite(result["x"])) and np.all(np.isfinite(result["tau"]))


COMPARE = ["compare", "paper", "--t-end", "6", "--seeds", "1", "--conditions", "ideal",
           "delay-5ms", "--sources", "virtual-manipulator", "finite-difference",
           "--workers", "1", "--quiet"]


def _counting_runs(monkeypatch: pytest.MonkeyPatch, stop_at: int | None) -> list[str]:
    """The names of the full runs (t_end 6 s) simulated from now on; Ctrl-C at ``stop_at``.

    Patched where the comparison's runs look it up (:mod:`armsync.studies.comparison`) and
    at its home.
    """
    import armsync.engines.simulator
    import armsync.studies.comparison

    real = getattr(armsync.engines.simulator.simulate, "real", armsync.engines.simulator.simulate)
    ran: list[str] = []

    def counting(sc: object, progress: object = None) -> object:
        if sc.simulation.t_end == 6.0:  # type: ignore[attr-defined]  # not a compile run
            if len(ran) == stop_at:
                raise KeyboardInterrupt
            ran.append(sc.name)  # type: ignore[attr-defined]
        return real(sc, progress)  # type: ignore[arg-type]

    counting.real = real  # type: ignore[attr-defined]
    monkeypatch.setattr(armsync.engines.simulator, "simulate", counting)
    monkeypatch.setattr(armsync.studies.comparison, "simulate", counting)
    return ran


@pytest.mark.parametrize(("extra", "table", "runs"), [
    ((), "comparison.csv", 4),
    (("--bandwidths", "1"), "frontier.csv", 6),  # with the oracle at each condition
])
def test_an_interrupted_compare_keeps_its_finished_runs_and_resumes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, extra: tuple[str, ...], table: str,
        runs: int) -> None:
    """Issue 29 item 14: Ctrl-C during `compare` removed its directory and every finished run."""
    from armsync.cli import main

    out = tmp_path / "cmp"
    first = _counting_runs(monkeypatch, stop_at=3)
    assert main([*COMPARE, *extra, "--out", str(out)]) == 130  # Ctrl-C in the 4th run
    assert len(first) == 3
    assert len(list((out / "runs").glob("*.json"))) == 3  # the finished runs are kept
    resumed = _counting_runs(monkeypatch, stop_at=None)
    assert main([*COMPARE, *extra, "--out", str(out)]) == 0  # the same command: resumed
    assert len(resumed) == runs - 3 and not set(resumed) & set(first)  # only the others ran
    fresh = _counting_runs(monkeypatch, stop_at=None)
    assert main([*COMPARE, *extra, "--out", str(tmp_path / "fresh")]) == 0
    assert len(fresh) == runs
    assert (out / table).read_text() == (tmp_path / "fresh" / table).read_text()


def test_a_compare_on_the_directory_of_another_compare_is_refused(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
        ) -> None:
    from armsync.cli import main

    out = tmp_path / "cmp"
    _counting_runs(monkeypatch, stop_at=1)
    assert main([*COMPARE, "--out", str(out)]) == 130
    capsys.readouterr()
    ran = _counting_runs(monkeypatch, stop_at=None)
    assert main([*COMPARE, "--out", str(out), "--set", "virtual.L1=2.0"]) == 2
    assert "holds the runs of another compare" in capsys.readouterr().err and ran == []
    assert main([*COMPARE, "--out", str(out), "--set", "virtual.L1=2.0", "--force"]) == 0
    assert len(ran) == 4  # --force starts again
