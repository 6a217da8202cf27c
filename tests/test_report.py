"""``armsync report``: one offline HTML page per output directory, checked in Chromium.

The browser is Debian's ``chromium`` (``./dev`` and ``.ci/run`` install it); Playwright
drives it with every request other than ``file:`` and ``data:`` refused and recorded, so
a page that needs the network fails here.
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from matplotlib.colors import to_hex, to_rgb

import armsync.outputs.animate_scene as anim
from armsync.cli import main
from armsync.outputs import palette
from armsync.report.figures import MAX_POINTS
from armsync.results.timeseries import read_timeseries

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
#: A list sweep with one point of each outcome: ok, singular (paper-approx-model stops at
#: t = 14.2 s), failed (a leader start outside the workspace); a vector parameter.
LIST_SWEEP = """name = "outcomes"
base = "paper-approx-model"
seed = 3

[overrides]
"simulation.mode" = "sampled"

[list]
"simulation.t_end" = [6.0, 15.0, 6.0]
"initial.x_m" = [[0.7, 0.2], [0.7, 0.25], [9.0, 9.0]]
"""
RANDOM_SWEEP = """name = "drawn"
base = "paper"
seed = 5

[overrides]
"simulation.mode" = "sampled"
"simulation.t_end" = 6.0

[random]
count = 3
"sensors.noise_std" = {dist = "loguniform", low = 1e-6, high = 1e-3}
"""


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One directory of each kind, each made by the CLI as a user would."""
    root = tmp_path_factory.mktemp("report")
    (root / "tiny.toml").write_text(TINY_SWEEP)
    (root / "list.toml").write_text(LIST_SWEEP)
    (root / "random.toml").write_text(RANDOM_SWEEP)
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
        "sweep-list": ["sweep", str(root / "list.toml"), "--workers", "1"],
        "sweep-random": ["sweep", str(root / "random.toml"), "--workers", "1"],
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
#: run: norms 3, Figure 2 3 x 2 panels x 2 components, tips 4, torques 4; ur: norms 2 x 3,
#: Figure 2 3 x 4 panels x 3, tips 2 x 4, torques 12; a sweep: 3 panels per parameter.
EXPECTED = {"run": (4, 23), "stopped": (4, 23), "ur": (5, 6 + 36 + 8 + 12),
            "theory": (4, 23), "comparison": (2, 4), "sweep-gains": (1, 2), "sweep": (1, 3),
            "sweep-list": (3, 3 * 3), "sweep-random": (1, 3)}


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


# -- the figures' data, read back from the page ---------------------------------------

_NEWPLOT = re.compile(r'Plotly\.newPlot\(\s*"(plot-\d+)",\s*')


def _array(value: Any) -> Any:
    """A trace's array as plotly writes it: a list, or typed ``{dtype, bdata}``."""
    if isinstance(value, dict) and "bdata" in value:
        return np.frombuffer(base64.b64decode(value["bdata"]), dtype=value["dtype"])
    return value


def page_figures(html: str) -> list[dict[str, Any]]:
    """The figures of a report page (``data`` and ``layout``), in page order."""
    decoder = json.JSONDecoder()
    figs = []
    for m in _NEWPLOT.finditer(html):
        data, end = decoder.raw_decode(html, m.end())
        layout, _ = decoder.raw_decode(html, html.index("{", end))
        figs.append({"id": m.group(1), "data": data, "layout": layout})
    return figs


def _figures(outputs: dict[str, Path], kind: str) -> list[dict[str, Any]]:
    figs = page_figures((outputs[kind] / "report.html").read_text())
    assert len(figs) == EXPECTED[kind][0]
    return figs


#: Units a hover label may name (SI, as the axes).
UNIT = re.compile(r" (s|m|m/s|rad|rad/s|N m|N m/s|1/s|Hz|kg)(<| |$)")


@pytest.mark.parametrize("kind", list(EXPECTED))
def test_every_hover_label_names_its_units(outputs: dict[str, Path], kind: str) -> None:
    for fig in _figures(outputs, kind):
        for trace in fig["data"]:
            template = trace.get("hovertemplate", "")
            assert UNIT.search(template), (fig["id"], trace.get("name"), template)


def test_hover_labels_of_a_run(outputs: dict[str, Path]) -> None:
    norms, fig2, tips, torques = _figures(outputs, "run")
    assert norms["data"][0]["hovertemplate"].startswith("t = %{x:.3f} s<br>|x - x_m| = ")
    assert tips["data"][1]["hovertemplate"] == ("x = %{x:.4f} m<br>y = %{y:.4f} m"
                                                "<extra>leader x_m</extra>")
    assert " N m<extra>follower joint 2</extra>" in torques["data"][-1]["hovertemplate"]
    units = [t["hovertemplate"].split(" = %{y:.4g} ")[1].split("<")[0] for t in fig2["data"]]
    assert units.count("m") == units.count("m/s") == 6


def test_interactive_figure2_has_positions_and_velocities(outputs: dict[str, Path]) -> None:
    """The paper's Figure 2: rows x - x_m, x_v - x_m, x - x_v; positions, then velocities."""
    fig2 = _figures(outputs, "run")[1]
    t, sig = read_timeseries(outputs["run"] / "timeseries.csv")
    titles = [a["text"] for a in fig2["layout"]["annotations"]]
    assert titles == ["x - x_m [m]", "d/dt(x - x_m) [m/s]", "x_v - x_m [m]",
                      "d/dt(x_v - x_m) [m/s]", "x - x_v [m]", "d/dt(x - x_v) [m/s]"]
    pairs = [("x", "x_m"), ("dx", "dx_m"), ("x_v", "x_m"), ("dx_v", "dx_m"), ("x", "x_v"),
             ("dx", "dx_v")]
    traces = fig2["data"]
    assert len(traces) == 2 * len(pairs)
    step = math.ceil(t.size / MAX_POINTS)  # long series are strided
    for k, (a, b) in enumerate(pairs):
        for i in range(2):
            trace = traces[2 * k + i]
            assert np.allclose(_array(trace["x"]), t[::step])
            assert np.allclose(_array(trace["y"]), (sig[a][:, i] - sig[b][:, i])[::step],
                               rtol=0, atol=1e-9), (a, b, i)
    velocity = np.abs(_array(traces[2]["y"]))  # d/dt(x - x_m), x component
    assert velocity.max() > 1e-3  # the follower moves: not a column of zeros


def test_report_colours_are_the_animation_s(outputs: dict[str, Path]) -> None:
    """One palette: the report's arms, the animation's and Figure 2's components agree."""
    same = {"leader x_m": anim.LEADER_COLOR, "virtual x_v": anim.VIRTUAL_COLOR,
            "follower x": anim.FOLLOWER_COLOR, "desired x_d": anim.PATH_COLOR}
    _, fig2, tips, torques = _figures(outputs, "run")
    by_name = {t["name"]: t["line"]["color"] for t in tips["data"]}
    for name, color in same.items():
        assert to_rgb(by_name[name]) == to_rgb(color), name
    assert to_rgb(anim.LEADER_COLOR) != to_rgb(anim.FOLLOWER_COLOR)
    for trace in torques["data"]:
        arm = trace["name"].split()[0]
        assert to_rgb(trace["line"]["color"]) == to_rgb(same[f"{arm} x_m" if arm == "leader"
                                                             else f"{arm} x"])
    # Figure 2 in the page and in figure2.png: the same colour per component
    import matplotlib.pyplot as plt

    import armsync
    from armsync.config.files import load_scenario
    from armsync.outputs.plots import figure2

    fig = figure2(armsync.simulate(load_scenario(outputs["run"] / "scenario.toml")))
    png = [to_hex(line.get_color()) for line in fig.axes[0].get_lines()[:2]]
    plt.close(fig)
    page = [fig2["data"][i]["line"]["color"] for i in range(2)]
    assert png == page == list(palette.COMPONENTS[:2])


def test_sweep_report_plots_the_metrics_against_the_swept_parameter(
        outputs: dict[str, Path]) -> None:
    rows = pq.read_table(outputs["sweep"] / "results.parquet").to_pylist()
    (fig,) = _figures(outputs, "sweep")
    assert "virtual.L1" in fig["layout"]["title"]["text"]
    panels = [t for t in fig["data"] if t["name"] == "ok"]
    assert len(panels) == 3
    rms, at_end, torque = ([dict(zip(_array(t["x"]), _array(t["y"]), strict=True))
                            for t in panels])
    for r in rows:
        L1 = float(json.loads(r["override.virtual.L1"]))
        assert rms[L1] == pytest.approx(r["errors.sync.position.rms"], rel=1e-12)
        assert at_end[L1] == pytest.approx(r["errors.sync.position.at_end"], rel=1e-12)
        peak = max(json.loads(r["max_abs_joint_torque_Nm.follower"]))
        assert torque[L1] == pytest.approx(peak, rel=1e-12)
    assert "virtual.L1 = %{x:.4g} 1/s" in panels[0]["hovertemplate"]
    assert panels[0]["text"][0].startswith("point 0 rep 0 (seed ")


def test_sweep_report_colours_points_by_status(outputs: dict[str, Path]) -> None:
    figs = _figures(outputs, "sweep-list")
    titles = [f["layout"]["title"]["text"] for f in figs]
    assert [t.rsplit(" ", 1)[1] for t in titles] == ["simulation.t_end", "initial.x_m[1]",
                                                     "initial.x_m[2]"]
    traces = figs[0]["data"]
    statuses = {t["name"] for t in traces}
    assert statuses == {"ok", "singular", "failed"}
    for t in traces:
        assert t["marker"]["color"] == palette.STATUS_COLORS[t["name"]]
    failed = [t for t in traces if t["name"] == "failed"]
    assert len(failed) == 3 and all(t["marker"]["symbol"] == "x" for t in failed)
    assert "outside the open workspace" in failed[0]["text"][0]
    assert "no metrics" in failed[0]["hovertemplate"]
    singular = [t for t in traces if t["name"] == "singular"][0]
    assert list(_array(singular["x"])) == [15.0]
    assert len(set(palette.STATUS_COLORS.values())) == len(palette.STATUS_COLORS)


def test_sweep_report_of_a_random_sweep(outputs: dict[str, Path]) -> None:
    rows = pq.read_table(outputs["sweep-random"] / "results.parquet").to_pylist()
    (fig,) = _figures(outputs, "sweep-random")
    drawn = sorted(float(r["override.sensors.noise_std"]) for r in rows)
    ok = [t for t in fig["data"] if t["name"] == "ok"][0]
    assert sorted(_array(ok["x"])) == pytest.approx(drawn, rel=1e-12)
    assert len(set(drawn)) == 3
    assert " rad<br>" in ok["hovertemplate"]
    log = fig["layout"]["xaxis"].get("type") == "log"
    assert log == (drawn[-1] / drawn[0] >= 100)  # a log axis where the draws span decades
