"""The output-directory manifest (issue 29, "Nothing lost, nobody in").

``OUT/.armsync-manifest.json`` is written before any output, lists every file armsync
writes there, and is completed last: it alone marks a directory as armsync's, and
``--force`` removes only what it lists. A full disk stops with exit status 3 and one line.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import armsync.outputs.run_dir
from armsync.atomic import MANIFEST
from armsync.cli import main

SHORT = ["--t-end", "0.5", "--mode", "sampled", "--quiet"]
RUN_FILES = {"timeseries.csv", "metrics.json", "scenario.toml", "versions.json", "figure2.png",
             "command.json"}


def _run(out: Path, *extra: str) -> int:
    return main(["run", "paper", "--out", str(out), *SHORT, *extra])


def _manifest(out: Path) -> dict[str, object]:
    doc = json.loads((out / MANIFEST).read_text())
    assert isinstance(doc, dict)
    return doc


def test_a_complete_run_lists_its_files_in_the_manifest(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert _run(out) == 0
    doc = _manifest(out)
    assert doc["format"] == "armsync-outputs" and doc["state"] == "complete"
    assert doc["armsync"] and str(doc["command"]).startswith("armsync run paper")
    assert set(doc["files"]) == RUN_FILES  # type: ignore[arg-type]
    assert {p.name for p in out.iterdir()} == RUN_FILES | {MANIFEST}


def test_force_keeps_foreign_files_beside_an_earlier_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Item 11: --force removed my_notes.txt and raw_data/ lying beside a run's outputs."""
    out = tmp_path / "out"
    assert _run(out) == 0
    (out / "my_notes.txt").write_text("precious")
    (out / "raw_data").mkdir()
    (out / "raw_data" / "trial1.csv").write_text("1,2,3\n")
    capsys.readouterr()
    assert _run(out) == 2  # still refused without --force
    assert "holds the outputs of `armsync run paper" in capsys.readouterr().err
    assert _run(out, "--force") == 0
    err = capsys.readouterr().err
    assert "kept 2 entries armsync did not write: my_notes.txt, raw_data" in err
    assert (out / "my_notes.txt").read_text() == "precious"
    assert (out / "raw_data" / "trial1.csv").read_text() == "1,2,3\n"
    assert set(_manifest(out)["files"]) == RUN_FILES  # type: ignore[arg-type]
    assert json.loads((out / "command.json").read_text())["argv"][-1] == "--force"


@pytest.mark.parametrize("command_json", ['{"name": "my build"}', "not even JSON",
                                          '{"command": "make all", "argv": ["make", "all"]}'])
@pytest.mark.parametrize("force", [False, True])
def test_a_foreign_command_json_does_not_mark_a_directory(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], command_json: str,
        force: bool) -> None:
    """Item 12: any command.json made a directory armsync's, and --force deleted it all."""
    out = tmp_path / "thesis"
    (out / "src").mkdir(parents=True)
    (out / "src" / "main.c").write_text("int main;")
    (out / "thesis.tex").write_text("precious")
    (out / "command.json").write_text(command_json)
    assert _run(out, *(["--force"] if force else [])) == 2
    err = capsys.readouterr().err
    assert "holds files armsync did not write (command.json, src, thesis.tex)" in err
    assert "`?`" not in err
    assert (out / "thesis.tex").read_text() == "precious"
    assert (out / "src" / "main.c").read_text() == "int main;"
    assert (out / "command.json").read_text() == command_json
    assert not (out / MANIFEST).exists()


def test_a_manifest_names_only_plain_entries_of_its_directory(tmp_path: Path) -> None:
    """A manifest listing a path outside its directory never makes --force remove it."""
    out = tmp_path / "out"
    assert _run(out) == 0
    (tmp_path / "outside.txt").write_text("precious")
    doc = _manifest(out)
    doc["files"] = [*doc["files"], "../outside.txt", "/etc/hostname", ".."]  # type: ignore[misc]
    (out / MANIFEST).write_text(json.dumps(doc))
    assert _run(out, "--force") == 0
    assert (tmp_path / "outside.txt").read_text() == "precious"


def _stop_at_figure(sig: int) -> Callable[..., None]:
    """A stand-in for a writer that receives ``sig`` (Ctrl-C for SIGINT) when called."""
    def stop(*args: object, **kwargs: object) -> None:
        if sig == signal.SIGINT:
            raise KeyboardInterrupt
        os.kill(os.getpid(), sig)

    return stop


@pytest.mark.parametrize(("sig", "word"), [(signal.SIGINT, "interrupted"),
                                           (signal.SIGTERM, "terminated")])
def test_a_run_stopped_while_writing_is_armsync_s_and_force_replaces_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
        sig: int, word: str) -> None:
    """Item 13: after Ctrl-C or SIGTERM (no command.json) armsync refused its own outputs."""
    out = tmp_path / "out"
    with monkeypatch.context() as m:
        m.setattr(armsync.outputs.run_dir, "save_figure", _stop_at_figure(sig))
        assert _run(out) == 130
    assert word in capsys.readouterr().err
    assert not (out / "command.json").exists() and (out / "timeseries.csv").exists()
    doc = _manifest(out)
    assert doc["state"] == "interrupted"
    assert {"timeseries.csv", "metrics.json"} <= set(doc["files"])  # type: ignore[arg-type]
    assert _run(out) == 2
    assert "holds the outputs of `armsync run paper" in capsys.readouterr().err
    assert _run(out, "--force") == 0
    assert {p.name for p in out.iterdir()} == RUN_FILES | {MANIFEST}
    assert _manifest(out)["state"] == "complete"


KILLED_AT_FIGURE = """
import os, signal, sys
import armsync.atomic, armsync.outputs.run_dir

def figure(fig, path, dpi=120):
    def half(f):
        f.write(b"half a png")
        f.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    armsync.atomic.write_atomic(path, half)

armsync.outputs.run_dir.save_figure = figure
from armsync.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_killed_run_leaves_a_manifest_and_force_removes_its_debris(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Item 13: after SIGKILL armsync called its own outputs and temporary files foreign."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", KILLED_AT_FIGURE, "run", "paper", "--out",
                           str(out), *SHORT], capture_output=True, text=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    debris = [p.name for p in out.glob(".figure2.png.*.tmp")]
    assert debris, sorted(p.name for p in out.iterdir())
    doc = _manifest(out)
    assert doc["state"] == "running" and "figure2.png" in doc["files"]  # type: ignore[operator]
    assert _run(out) == 2
    assert "holds the outputs of `armsync run paper" in capsys.readouterr().err
    assert _run(out, "--force") == 0
    assert {p.name for p in out.iterdir()} == RUN_FILES | {MANIFEST}


def test_a_run_killed_before_any_output_is_taken_over_without_force(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / MANIFEST).write_text(json.dumps({
        "format": "armsync-outputs", "armsync": "0", "command": "armsync run paper",
        "argv": ["armsync", "run", "paper"], "started_utc": "2026-01-01T00:00:00+00:00",
        "state": "running", "files": []}))
    assert _run(out) == 0
    assert _manifest(out)["state"] == "complete"


def test_a_directory_of_an_older_armsync_is_refused_with_how_to_clean_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "old"
    assert _run(out) == 0
    (out / MANIFEST).unlink()  # as written before the manifest
    (out / "notes.txt").write_text("mine")
    assert _run(out) == 2
    assert "holds the outputs of `armsync run paper" in capsys.readouterr().err
    assert _run(out, "--force") == 2
    err = capsys.readouterr().err
    assert "written by an armsync without a manifest" in err and "remove its files by hand" in err
    assert {p.name for p in out.iterdir()} == RUN_FILES | {"notes.txt"}


def test_files_added_to_a_run_directory_later_are_listed(tmp_path: Path) -> None:
    """`armsync animate` writes into a run directory: its files join the manifest."""
    out = tmp_path / "out"
    assert _run(out) == 0
    assert main(["animate", str(out), "--no-mp4", "--max-frames", "3", "--quiet"]) == 0
    assert "animation.gif" in _manifest(out)["files"]  # type: ignore[operator]
    assert _run(out, "--force") == 0
    assert not (out / "animation.gif").exists()


SWEEP = ('name = "s"\nbase = "paper"\n[overrides]\n"simulation.mode" = "sampled"\n'
         '"simulation.t_end" = 0.3\n[grid]\n"virtual.L1" = [1.0, 2.0]\n')


def test_an_interrupted_sweep_resumes_and_its_manifest_lists_everything(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sweep = tmp_path / "s.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    argv = ["sweep", str(sweep), "--out", str(out), "--quiet", "--workers", "1",
            "--keep-results"]
    import armsync.studies.sweep

    with monkeypatch.context() as m:
        m.setattr(armsync.studies.sweep, "write_table", _stop_at_figure(signal.SIGINT))
        assert main(argv) == 130
    assert _manifest(out)["state"] == "interrupted"
    assert main(argv) == 0  # resumed, no --force
    doc = _manifest(out)
    assert doc["state"] == "complete"
    assert {p.name for p in out.iterdir()} - {MANIFEST} == set(doc["files"])  # type: ignore
    assert {"points", "runs", "sweep.json", "results.parquet"} <= set(doc["files"])  # type: ignore


FULL_AT = 150_000  # bytes: metrics.json and figure2.png fit, timeseries.csv (~285 kB) does not

FULL_DISK = f"""
import resource, sys
import armsync.outputs.run_dir
from armsync.cli import main

save_result = armsync.outputs.run_dir.save_result

def full_disk_then_save(*args, **kwargs):  # the disk fills up after the simulation
    resource.setrlimit(resource.RLIMIT_FSIZE, ({FULL_AT}, resource.RLIM_INFINITY))
    return save_result(*args, **kwargs)

armsync.outputs.run_dir.save_result = full_disk_then_save
sys.exit(main(sys.argv[1:]))
"""


def test_a_full_disk_is_exit_3_with_one_line_and_keeps_what_fits(tmp_path: Path) -> None:
    """Item 15: a full disk was an OSError traceback called "internal error (a bug)".

    A file-size limit stands for the full disk: writes past it fail with EFBIG (Python
    ignores SIGXFSZ), as they fail with ENOSPC on a full disk.
    """
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", FULL_DISK, "run", "paper", "--out", str(out),
                           *SHORT], capture_output=True, text=True, timeout=300)
    err = proc.stderr
    assert proc.returncode == 3, err
    assert "Traceback" not in err and "internal error" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("armsync: stopped: cannot write ") and "timeseries.csv" in last
    assert "what was written before is kept" in last
    assert json.loads((out / "metrics.json").read_text())["status"] == "ok"
    assert (out / "figure2.png").stat().st_size > 0
    assert not (out / "timeseries.csv").exists() and not list(out.glob(".*.tmp"))
    doc = _manifest(out)
    assert doc["state"] == "failed"
    assert {"metrics.json", "scenario.toml", "figure2.png"} <= set(doc["files"])  # type: ignore
    assert _run(out) == 2  # still armsync's (item 13): kept, and --force replaces it
    assert _run(out, "--force") == 0 and (out / "timeseries.csv").exists()


def test_a_full_disk_outside_the_outputs_is_exit_3_too(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Item 15: a cache written during the run (numba's) meets the full disk first."""
    import errno

    import armsync.engines.simulator

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", "/cache/index.nbi")

    monkeypatch.setattr(armsync.engines.simulator, "simulate", full)
    out = tmp_path / "out"
    assert _run(out) == 3
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1
    assert err.startswith("armsync: stopped: [Errno 28] No space left on device: "
                          "'/cache/index.nbi'")
    assert not out.exists()  # nothing was written: no trace left
