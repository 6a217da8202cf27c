"""Runs that stop say so (issue 17, second group): exit 3 with the data up to the stop,
exit 2 for input that cannot be a scenario, and torque ratings reported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from armsync.cli import main


def _write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


@pytest.mark.parametrize(("body", "mode", "reason"), [
    ("[follower_control]\nK_d = 1e308\n", "continuous", "non-finite state"),
    ("[simulation]\ndivergence_bound = 0.5\n", "continuous", "divergence bound 0.5"),
    ("[simulation]\ndivergence_bound = 0.5\n", "sampled", "divergence bound 0.5"),
])
def test_a_run_that_cannot_go_on_is_diverged_exit_3_with_its_files(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, mode: str,
        reason: str) -> None:
    sc = _write(tmp_path, "s.toml", f'base = "paper"\n{body}')
    out = tmp_path / "out"
    assert main(["run", str(sc), "--out", str(out), "--mode", mode, "--t-end", "2",
                 "--quiet"]) == 3
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "diverged" and reason in metrics["failure"]["reason"]
    assert (out / "timeseries.csv").is_file() and (out / "figure2.png").is_file()
    assert "internal error" not in capsys.readouterr().err


def test_the_summary_of_a_run_stopped_at_its_first_sample_is_printed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sc = _write(tmp_path, "s.toml", 'base = "paper"\n[simulation]\nmode = "sampled"\n'
                                    'divergence_bound = 0.5\n')
    assert main(["run", str(sc), "--out", str(tmp_path / "out")]) == 3
    printed = capsys.readouterr()
    assert "STOPPED at t = 0.0000 s" in printed.out and "follower [—, —]" in printed.out
    assert "Traceback" not in printed.err


@pytest.mark.parametrize(("name", "text", "message"), [
    ("huge.toml", 'base = "paper"\n[leader]\na1 = 1e308\n', "leader.a1: 1e+308 is too large"),
    ("binary.toml", b'base = "paper"\nname = "\xff\xfe"\n', "not a UTF-8 text file"),
])
def test_input_that_cannot_be_a_scenario_is_exit_2_naming_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, text: str | bytes,
        message: str) -> None:
    path = _write(tmp_path, name, text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err


def test_a_binary_sweep_file_is_exit_2(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, "s.toml", b'name = "x"\nbase = "paper"\n\xff\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert "s.toml" in capsys.readouterr().err


def test_torque_ratings_are_reported_where_a_run_exceeds_them(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sc = _write(tmp_path, "s.toml", 'base = "paper"\n[simulation]\nmode = "sampled"\n'
                                    '[follower]\ntau_max1 = 2000.0\ntau_max2 = 1000.0\n')
    assert main(["run", str(sc), "--out", str(tmp_path / "out")]) == 0
    assert ("WARNING: follower joint 1 exceeds its torque rating 2000 N m"
            in capsys.readouterr().out)
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["torque_rating_Nm"] == {"leader": [None, None], "follower": [2000.0, 1000.0]}
    (joint,) = metrics["torque_rating_exceeded"]["follower"]
    assert joint["joint"] == 1 and joint["peak_over_rating"] == pytest.approx(3074.2 / 2000,
                                                                             rel=1e-3)
    assert metrics["torque_rating_exceeded"]["leader"] == []


def test_urdf_arms_are_rated_by_their_effort_limits() -> None:
    import armsync
    from armsync.models.base import torque_rating

    ur10 = armsync.load_scenario("ur5-to-ur10").follower
    assert torque_rating(ur10).tolist() == [330.0, 330.0, 150.0, 54.0, 54.0, 54.0]


def test_python_dash_m_and_version() -> None:
    from armsync import __version__

    done = subprocess.run([sys.executable, "-m", "armsync", "--version"], capture_output=True,
                          text=True, check=True, timeout=120)
    assert done.stdout.strip() == f"armsync {__version__}"
    assert (Path(__file__).parents[1] / "LICENSE").read_text().startswith("BSD 3-Clause")


@pytest.mark.parametrize(("argv", "message"), [
    (["theory", "paper", "--ell", "0.5"], "--ell: must be a finite number >= 1"),
    (["compare", "paper", "--seeds", "0"], "--seeds: must be a finite number >= 1"),
    (["run", "paper", "--rate", "-5"], "--rate: must be a finite number > 0"),
    (["run", "paper", "--t-end", "nan"], "--t-end: must be a finite number > 0"),
    (["sweep", "paper-sensor-noise", "--workers", "0"], "--workers: must be"),
])
def test_bad_options_are_refused_before_anything_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
        message: str) -> None:
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--out", str(tmp_path / "out")])
    assert stop.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_bad_rate_is_blamed_on_the_option_that_set_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "paper", "--rate", "0.33", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "simulation.sample_rate_hz" in err and "(set by --rate on the command line)" in err
    assert "--t-end" not in err


def test_a_path_through_a_singular_point_names_its_end_points(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sc = _write(tmp_path, "s.toml", 'base = "paper"\n[path]\nx_start = [0.2, 0.2]\n'
                                    'x_end = [-0.2, -0.2]\n')
    assert main(["run", str(sc), "--out", str(tmp_path / "o")]) == 2
    assert "path.x_start, path.x_end: the point" in capsys.readouterr().err


def test_a_closed_pipe_is_not_a_bug() -> None:
    done = subprocess.run(f"{sys.executable} -m armsync scenarios | head -n 1", shell=True,
                          capture_output=True, text=True, timeout=300)
    assert done.stdout.strip() and "internal error" not in done.stderr
    assert "Traceback" not in done.stderr


def test_ctrl_c_during_a_run_is_a_clean_exit(tmp_path: Path) -> None:
    import signal

    from armsync.atomic import LOCK, MANIFEST
    from tests.waiting import wait_until

    out = tmp_path / "out"
    slow = _write(tmp_path, "slow.toml", 'base = "paper"\n[simulation]\nbackend = "numpy"\n'
                  'mode = "sampled"\nt_end = 600.0\n')  # 10 min simulated: never reached
    # a shell's background job ignores SIGINT, and a child inherits that: give it Ctrl-C back
    proc = subprocess.Popen([sys.executable, "-m", "armsync", "run", str(slow), "--out",
                             str(out)], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:  # its manifest written: imports done, the directory locked, the run under way
        wait_until(lambda: (out / MANIFEST).is_file(), f"{out / MANIFEST} (the run started)",
                   proc=proc)
    except AssertionError as exc:
        proc.kill()
        raise AssertionError(f"{exc}; its stderr:\n{proc.communicate()[1]}") from None
    assert (out / LOCK).read_text().strip() == str(proc.pid)  # this run's lock, to be removed
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    assert not (out / LOCK).exists()


def test_a_missing_optional_dependency_names_the_extra(tmp_path: Path) -> None:
    # a plain install has no Pinocchio, MuJoCo or Dask: block their imports in a fresh process
    code = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("pinocchio", "mujoco", "distributed"):
            raise ModuleNotFoundError(f"No module named {name!r}")
        return None
sys.meta_path.insert(0, Block())
import importlib.util
importlib.util.find_spec = lambda name, *a: None if name == "mujoco" else _find(name, *a)
from armsync.cli import main
codes = [main(["run", "paper", "--out", sys.argv[1] + "/a", "--t-end", "0.2", "--quiet"]),
         main(["run", "ur5-to-ur10", "--out", sys.argv[1] + "/b", "--quiet"]),
         main(["run", "paper-mujoco", "--out", sys.argv[1] + "/c", "--quiet"])]
print(codes)
"""
    code = code.replace("import importlib.util\n", "import importlib.util\n"
                        "_find = importlib.util.find_spec\n")
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                          text=True, timeout=300)
    assert done.stdout.strip() == "[0, 2, 2]", done.stderr
    assert "leader.model: 'urdf' needs the optional extra: pip install 'armsync[urdf]'" \
        in done.stderr
    assert "plant.backend: 'mujoco' needs the optional extra" in done.stderr
    assert "internal error" not in done.stderr


def test_set_overrides_scenario_fields_from_the_command_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["run", "paper", "--out", str(out), "--quiet", "--mode", "sampled",
                 "--t-end", "0.5", "--set", "virtual.L1=2.0", "--set", "follower.drive=torque",
                 "--set", "follower_control.model.m_l1=60.0"]) == 0
    import tomllib

    written = tomllib.loads((out / "scenario.toml").read_text())
    assert written["virtual"]["L1"] == [[2.0, 0.0], [0.0, 2.0]]
    assert written["follower"]["drive"] == "torque"
    assert written["follower_control"]["model"] == {"m_l1": 60.0}
    for bad, message in (("virtual.L3=1", "virtual.L3: unknown key"),
                         ("nodot=1", "--set nodot=1: expected TABLE.FIELD=VALUE"),
                         ("virtual.L1=-1", "virtual.L1: must be positive definite")):
        assert main(["run", "paper", "--out", str(tmp_path / "o2"), "--set", bad]) == 2
        assert message in capsys.readouterr().err
