"""Output directories (issue 17, third group): checked before the run, never merged
silently, one writer at a time; the policy of :mod:`armsync.cli.outdir`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from armsync.atomic import render_atomic
from armsync.cli import main
from armsync.cli.outdir import LOCK

SHORT = ["--t-end", "0.5", "--mode", "sampled", "--quiet"]


def _run(out: Path, *extra: str) -> int:
    return main(["run", "paper", "--out", str(out), *SHORT, *extra])


@pytest.mark.parametrize("where", ["file", "under-file", "unwritable"])
def test_a_bad_out_is_exit_2_before_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            where: str) -> None:
    target = tmp_path / "x"
    target.write_text("a file")
    # /proc refuses new entries even to root (file modes would not stop root)
    out = {"file": target, "under-file": target / "sub",
           "unwritable": Path("/proc/armsync-test/out")}[where]
    assert _run(out) == 2
    err = capsys.readouterr().err
    assert err.startswith("armsync: error: --out:") and "Traceback" not in err


def test_a_directory_of_another_run_is_refused_unless_force(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert _run(out) == 0
    # what `animate` left there, written as it writes (listed in the run's manifest)
    render_atomic([out / "animation.gif"], lambda tmps: tmps[0].write_bytes(b"GIF89a stale"))
    assert main(["theory", "paper", "--out", str(out), "--t-end", "0.5", "--quiet"]) == 2
    assert "holds the outputs of `armsync run paper" in capsys.readouterr().err
    assert (out / "animation.gif").exists()  # nothing touched
    assert main(["theory", "paper", "--out", str(out), "--t-end", "0.5", "--quiet",
                 "--force"]) == 0
    assert not (out / "animation.gif").exists()  # every file the manifest lists is replaced
    assert json.loads((out / "command.json").read_text())["argv"][1] == "theory"
    assert (out / "stability.json").exists()


def test_a_sweep_does_not_write_into_a_run_directory(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert _run(out) == 0
    assert main(["sweep", "paper-sensor-noise", "--out", str(out), "--quiet"]) == 2
    assert "holds the outputs of" in capsys.readouterr().err
    assert not (out / "sweep.json").exists()


def test_foreign_files_are_never_removed_even_with_force(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "home"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    for extra in ((), ("--force",)):
        assert _run(out, *extra) == 2
        assert "holds files armsync did not write (thesis.tex)" in capsys.readouterr().err
    assert (out / "thesis.tex").read_text() == "precious"


def test_the_current_directory_is_not_written_into_by_an_empty_out(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["run", "paper", "--out", "", *SHORT]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_one_writer_at_a_time(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / LOCK).write_text(f"{sleeper.pid}\n")  # another live process writes here
        assert _run(out) == 2
        assert f"is being written by process {sleeper.pid}" in capsys.readouterr().err
    finally:
        sleeper.kill()
        sleeper.wait()
    assert _run(out) == 0  # the writer is gone: its stale lock is taken over
    assert not (out / LOCK).exists()


def test_a_refused_run_leaves_no_new_directory(tmp_path: Path) -> None:
    out = tmp_path / "new"
    sc = tmp_path / "bad.toml"
    sc.write_text('base = "paper"\n[virtual]\nL3 = 1.0\n')
    assert main(["run", str(sc), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


def test_an_interrupted_sweep_is_resumed_in_its_own_directory(tmp_path: Path) -> None:
    sweep = tmp_path / "s.toml"
    sweep.write_text('name = "s"\nbase = "paper"\n[overrides]\n"simulation.mode" = "sampled"\n'
                     '"simulation.t_end" = 0.5\n[grid]\n"virtual.L1" = [1.0, 2.0]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    first = sorted((out / "points").glob("*.json"))
    first[0].unlink()  # as if killed before the last point
    (out / "command.json").unlink()
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    assert sorted((out / "points").glob("*.json")) == first
    versions = json.loads((out / "versions.json").read_text())
    assert versions["armsync"] and versions["numpy"]
