"""Progress on stderr: a bar on a terminal; in a redirected log a few plain lines, no bar.

Each test runs the command line in a child process, its stderr a file or a terminal
(a pseudo-terminal), as a user's shell would give it.
"""

from __future__ import annotations

import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios
from pathlib import Path

#: Runs the CLI with the bar's delay (1 s) set to ``{}`` seconds.
WITH_DELAY = ("import sys, armsync.engines.progress as p; p.DELAY_S = {}; from armsync.cli import "
              "main; sys.exit(main(sys.argv[1:]))")
#: No delay: a short task reports.
NO_DELAY = WITH_DELAY.format(0.0)
#: A delay longer than any command here takes, however loaded the machine (a report can
#: take more than the real second on a busy one).
LONG_DELAY = WITH_DELAY.format(3600.0)
RUN = ["run", "paper", "--mode", "continuous", "--t-end", "0.5"]
LINE = re.compile(r"^paper: +(\d+)% \(t = (\d+\.\d\d)/0\.50 s simulated, \d+ s\)$")


def _cli(code: str | None, argv: list[str], stderr: int, cwd: Path) -> int:
    cmd = [sys.executable, "-m", "armsync"] if code is None else [sys.executable, "-c", code]
    return subprocess.run([*cmd, *argv], stdout=subprocess.DEVNULL, stderr=stderr, cwd=cwd,
                          timeout=600, check=False).returncode


def test_a_redirected_log_gets_plain_lines_and_no_bar(tmp_path: Path) -> None:
    log = tmp_path / "stderr.log"
    with log.open("wb") as f:
        assert _cli(NO_DELAY, [*RUN, "--out", str(tmp_path / "a")], f.fileno(), tmp_path) == 0
    text = log.read_text()
    assert "\r" not in text and "|" not in text and "\x1b" not in text  # no bar redraws
    lines = text.splitlines()
    assert 1 <= len(lines) <= 10
    steps = [LINE.match(line) for line in lines]
    assert all(steps), lines
    percents = [int(m.group(1)) for m in steps if m]
    assert percents == sorted(set(percents)) and percents[-1] == 100
    assert all(p % 10 == 0 and p > 0 for p in percents)  # never a 0% line
    assert [m.group(2) for m in steps if m][-1] == "0.50"


def test_a_short_command_in_a_log_prints_nothing(tmp_path: Path) -> None:
    run = _run_dir(tmp_path)
    log = tmp_path / "stderr.log"
    with log.open("wb") as f:  # a command that ends within the delay
        assert _cli(LONG_DELAY, ["report", str(run)], f.fileno(), tmp_path) == 0
    assert log.read_text() == ""
    assert (run / "report.html").is_file()
    with log.open("wb") as f:  # the same report without the delay: it has steps to report
        assert _cli(NO_DELAY, ["report", str(run)], f.fileno(), tmp_path) == 0
    lines = log.read_text().splitlines()
    assert lines and all(re.match(r"^report: +\d+% \(\d+/\d+ step, \d+ s\)$", line)
                         for line in lines), lines


def _run_dir(tmp_path: Path) -> Path:
    out = tmp_path / "run"
    assert _cli(None, [*RUN, "--out", str(out), "--quiet"], subprocess.DEVNULL, tmp_path) == 0
    return out


def test_a_terminal_still_gets_the_bar(tmp_path: Path) -> None:
    master, slave = pty.openpty()
    # a terminal 100 columns wide (a fresh pseudo-terminal has 0: tqdm would draw nothing)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    try:
        status = _cli(NO_DELAY, [*RUN, "--out", str(tmp_path / "a")], slave, tmp_path)
        os.close(slave)
        chunks = []
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the child's side is closed and everything was read
                break
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(master)
    assert status == 0
    text = b"".join(chunks).decode(errors="replace")
    assert "\r" in text and "%|" in text and "/0.50 s simulated" in text
