"""``armsync report``: one offline HTML page per output directory, checked in Chromium.

The browser is Debian's ``chromium`` (``./dev`` and ``.ci/run`` install it); Playwright
drives it with every request other than ``file:`` and ``data:`` refused and recorded, so
a page that needs the network fails here.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import pytest

from armsync.cli import main

CHROMIUM = os.environ.get("ARMSYNC_CHROMIUM") or shutil.which("chromium")
TINY_SWEEP = """name = "tiny"
base = "paper"
seed = 1

[overrides]
"simulation.mode" = "sampled"
"simulation.t_end" = 6.0

[grid]
"virtual.L1" = [0.5, 1.0, 2.0]
"""


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One directory of each kind, each made by the CLI as a user would."""
    root = tmp_path_factory.mktemp("report")
    (root / "tiny.toml").write_text(TINY_SWEEP)
    commands = {
        "run": ["run", "paper", "--mode", "sampled", "--t-end", "8"],
        "stopped": ["run", "paper-approx-model", "--mode", "sampled"],
        "ur": ["run", "ur5-to-ur10", "--mode", "sampled", "--t-end", "1"],
        "theory": ["theory", "paper", "--t-end", "12"],
        "comparison": ["compare", "paper", "--seeds", "1", "--t-end", "6", "--conditions",
                       "ideal", "--sources", "virtual-manipulator", "finite-difference",
                       "--workers", "1"],
        "sweep-gains": ["sweep-gains", "paper", "--k", "1", "2", "--rules", "fixed",
                       "--workers", "1"],
        "sweep": ["sweep", str(root / "tiny.toml"), "--workers", "1"],
    }
    dirs = {}
    for kind, argv in commands.items():
        out = root / kind
        status = main([*argv, "--out", str(out), "--quiet"])
        assert status == (3 if kind == "stopped" else 0), kind
        assert main(["report", str(out), "--quiet"]) == 0
        dirs[kind] = out
    return dirs


def test_report_records_the_command_and_embeds_everything(outputs: dict[str, Path]) -> None:
    out = outputs["run"]
    cmd = json.loads((out / "command.json").read_text())
    assert cmd["argv"][:3] == ["armsync", "run", "paper"] and cmd["exit_status"] == 0
    html = (out / "report.html").read_text()
    assert cmd["command"] in html
    assert "<script src" not in html and "<link" not in html  # nothing fetched
    assert html.count('<img src="data:image/png;base64,') == 1  # figure2.png
    assert html.count('class="plotly-graph-div"') == 4
    metrics = json.loads((out / "metrics.json").read_text())
    assert f"{metrics['errors']['sync']['position']['rms']:.4g}" in html
    for field in ("K_p", "Lambda", "sample_rate_hz"):  # the scenario table
        assert f"<td>{field}</td>" in html
    assert "<td>numpy</td>" in html


def test_report_of_a_stopped_run_says_when_and_why(outputs: dict[str, Path]) -> None:
    html = (outputs["stopped"] / "report.html").read_text()
    assert 'class="status-bad">singular' in html and "stopped at t = 14.2" in html


def test_report_rejects_a_directory_that_is_not_an_output(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    assert main(["report", str(tmp_path)]) == 2
    assert "DIR:" in capsys.readouterr().err
    assert not (tmp_path / "report.html").exists()


@pytest.fixture(scope="module")
def browser() -> Any:
    if CHROMIUM is None:
        pytest.fail("Debian's chromium is needed for the report tests: `apt-get install "
                    "chromium` (./dev does it when run as root) or set ARMSYNC_CHROMIUM")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run"])
        yield b
        b.close()


#: Plots and traces each report must render: (figures, at least this many traces).
EXPECTED = {"run": (4, 17), "stopped": (4, 17), "ur": (5, 6 + 9 + 8 + 12),
            "theory": (4, 17), "comparison": (2, 4), "sweep-gains": (1, 2), "sweep": (1, 1)}


@pytest.mark.parametrize("kind", list(EXPECTED))
def test_report_renders_offline_in_chromium(outputs: dict[str, Path], browser: Any,
                                            kind: str) -> None:
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    console: list[str] = []
    errors: list[str] = []
    external: list[str] = []
    page.on("console", lambda m: console.append(f"{m.type}: {m.text}")
            if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r: Any) -> None:
        if r.request.url.startswith(("file:", "data:")):
            r.continue_()
        else:
            external.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto((outputs[kind] / "report.html").resolve().as_uri(), wait_until="load")
    n_figs, n_traces = EXPECTED[kind]
    page.wait_for_function(
        "n => document.querySelectorAll('.js-plotly-plot .main-svg').length >= n",
        arg=n_figs, timeout=30_000)
    found = page.evaluate("""() => ({
        figs: document.querySelectorAll('.plotly-graph-div').length,
        traces: document.querySelectorAll('.js-plotly-plot .trace').length,
        paths: Array.from(document.querySelectorAll('.js-plotly-plot .trace path'))
                    .filter(p => (p.getAttribute('d') || '').length > 20).length,
        images: Array.from(document.images).map(i => i.complete && i.naturalWidth > 0),
        title: document.title })""")
    page.close()
    assert found["figs"] == n_figs
    assert found["traces"] >= n_traces
    assert found["paths"] > 0  # lines or bars were drawn, not only empty axes
    pictures = [p for p in outputs[kind].iterdir() if p.suffix in (".png", ".gif")]
    assert len(found["images"]) == len(pictures) and all(found["images"])
    assert kind.split("-")[0] in found["title"] or "run" in found["title"]
    assert console == [] and errors == [] and external == []
