"""A sweep file is validated before any point runs (issue 17, sweeps): each case below is
exit 2 with the key named, not a table of failed points or a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from armsync.cli import main
from tests.waiting import wait_until

HEAD = 'name = "v"\nbase = "paper"\n'


@pytest.mark.parametrize(("body", "message"), [
    ('[overrides]\n"simulation.t_end" = "long"\n[grid]\n"virtual.L1" = [1.0, 2.0]\n',
     "overrides (or base): simulation.t_end: expected a number"),
    ('[random]\ncount = 2\n"virtual.L1" = {dist = "uniform", low = 1.0, high = 2.0, s = 3}\n',
     "random.virtual.L1: unknown parameter 's' for 'uniform'"),
    ('[random]\ncount = 2\n"follower_control.law" = {dist = "choice", values = "paper"}\n',
     "random.follower_control.law: choice needs values = a non-empty list"),
    ("grid = 3\n", "grid: expected a table"),
    ("list = [1, 2]\n", "list: expected a table"),
    ("overrides = 1\n", "overrides: expected a table"),
    ('[random]\ncount = 2\n"sensors.noise_std" = {dist = "loguniform", low = -1.0, high = 1e-3}\n',
     "random.sensors.noise_std: loguniform needs low and high > 0"),
])
def test_bad_sweep_files_are_refused_before_any_point(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, message: str) -> None:
    path = tmp_path / "s.toml"
    path.write_text(HEAD + body)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_value_only_some_points_get_wrong_is_still_a_failed_point(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"  # L1 = -1 is invalid for its point only: recorded, not refused
    path.write_text(HEAD + '[overrides]\n"simulation.mode" = "sampled"\n"simulation.t_end" = '
                    '0.2\n[grid]\n"virtual.L1" = [1.0, -1.0]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet",
                 "--workers", "1"]) == 0
    import json

    rows = [json.loads(p.read_text()) for p in sorted((tmp_path / "out" / "points").glob("*"))]
    assert [r["status"] for r in rows] == ["ok", "failed"]
    assert "virtual.L1" in rows[1]["error"]


def _sweep_file(tmp_path: Path) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(HEAD + '[overrides]\n"simulation.mode" = "sampled"\n"simulation.t_end" = '
                    '0.2\n[grid]\n"virtual.L1" = [1.0, 2.0]\n')
    return path


@pytest.mark.parametrize(("kind", "message"), [
    ("no-scheme", "expected an address like tcp://host:8786"),
    ("nobody-listens", "no Dask scheduler answered at {address} within 1 s"),
    ("not-dask", "no Dask scheduler answered at {address} within 1 s"),
], ids=["no-scheme", "nobody-listens", "not-dask"])
def test_a_wrong_scheduler_is_exit_2_within_seconds(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
        kind: str, message: str) -> None:
    """The wait for a scheduler is bounded by CONNECT_TIMEOUT_S (1 s here): the message says so."""
    import socket
    import threading

    import armsync.studies.sweep_dask

    monkeypatch.setattr(armsync.studies.sweep_dask, "CONNECT_TIMEOUT_S", 1)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    port = server.getsockname()[1]
    if kind == "not-dask":  # something else answers: an HTTP-like server sending garbage
        server.listen()

        def answer() -> None:
            while True:
                try:
                    conn, _ = server.accept()
                except OSError:
                    return
                conn.sendall(b"HTTP/1.0 200 OK\r\n\r\n" + b"\xff" * 4096)
                conn.close()
        threading.Thread(target=answer, daemon=True).start()
    else:
        server.close()  # nobody listens on that port
    address = {"no-scheme": f"127.0.0.1:{port}"}.get(kind, f"tcp://127.0.0.1:{port}")
    try:
        code = main(["sweep", str(_sweep_file(tmp_path)), "--out", str(tmp_path / "out"),
                     "--quiet", "--scheduler", address])
    finally:
        server.close()
    err = capsys.readouterr().err
    assert code == 2, err
    assert "--scheduler: " in err and "Traceback" not in err and address in err
    assert message.format(address=address) in err


def test_resume_does_not_trust_the_directory(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    import json

    path, out = _sweep_file(tmp_path), tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--quiet", "--workers", "1"]
    assert main(argv) == 0
    points = sorted((out / "points").glob("*.json"))
    points[0].write_text("{cut sh")  # a corrupt outcome: run again
    (out / "points" / "00099-000.json").write_text(json.dumps({"point": 99, "rep": 0}))
    (out / "points" / ".00001-000.json.abc.tmp").write_text("debris")
    (out / "command.json").unlink()  # as an interrupted sweep has none
    assert main(argv) == 0
    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["point"] for r in table] == [0, 1]  # the stray point 99 is not a row
    assert json.loads(points[0].read_text())["status"] == "ok"
    assert not list((out / "points").glob(".*.tmp"))
    (out / "sweep.json").write_text("garbage")
    (out / "command.json").unlink()
    assert main(argv) == 2
    assert "sweep.json is not a readable sweep record" in capsys.readouterr().err


def _slow_sweep(tmp_path: Path, count: int = 8) -> Path:
    path = tmp_path / "slow.toml"  # numpy-path points: ~1 s each, so a signal lands mid-sweep
    gains = ", ".join(str(1.0 + 0.25 * k) for k in range(count))
    path.write_text(HEAD + '[overrides]\n"simulation.mode" = "sampled"\n"simulation.t_end" = '
                    f'1.0\n"simulation.backend" = "numpy"\n[grid]\n"virtual.L1" = [{gains}]\n')
    return path


def _children(pid: int) -> list[int]:
    import subprocess

    done = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True,
                          text=True)
    return [int(p) for p in done.stdout.split()]


def _alive(pid: int) -> bool:
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def test_sigterm_stops_every_worker_and_the_sweep_resumes(tmp_path: Path) -> None:
    import json
    import signal
    import subprocess
    import sys

    path, out = _slow_sweep(tmp_path), tmp_path / "out"
    argv = [sys.executable, "-m", "armsync", "sweep", str(path), "--out", str(out), "--quiet",
            "--workers", "2"]
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
    wait_until(lambda: list((out / "points").glob("*.json")), "the sweep's first point",
               proc=proc)
    workers = _children(proc.pid)
    assert len(workers) >= 2
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "terminated" in err and "Traceback" not in err
    wait_until(lambda: not [w for w in workers if _alive(w)],  # no orphaned, blocked worker
               f"the end of the sweep's worker processes {workers}")
    done = len(list((out / "points").glob("*.json")))
    assert 1 <= done < 8 and not (out / ".armsync.lock").exists()
    assert subprocess.run(argv, capture_output=True, timeout=300).returncode == 0  # resumed
    rows = [json.loads(p.read_text()) for p in sorted((out / "points").glob("*.json"))]
    assert len(rows) == 8 and {r["status"] for r in rows} == {"ok"}


def test_a_killed_worker_is_retried_not_a_bug(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys

    path, out = _slow_sweep(tmp_path, 12), tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "armsync", "sweep", str(path), "--out",
                             str(out), "--quiet", "--workers", "2"], stderr=subprocess.PIPE,
                            text=True)
    wait_until(lambda: list((out / "points").glob("*.json")), "the sweep's first point",
               proc=proc)
    import os

    os.kill(_children(proc.pid)[0], signal.SIGKILL)  # the sweep has 11 points left
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err  # the pool was started again; its points ran once more
    assert "a sweep worker process died" in err and "starting the pool again" in err
    assert "internal error" not in err
    rows = [json.loads(p.read_text()) for p in sorted((out / "points").glob("*.json"))]
    assert len(rows) == 12 and {r["status"] for r in rows} == {"ok"}
