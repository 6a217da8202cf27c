"""One law in one place: the code matches its equation map, and every engine computes the same.

- every function named in docs/equations.md exists and carries the tag of its row;
- the tags of the laws live in one file each (no second copy of a law);
- the import graph has no circle and no source file is much over 400 lines;
- the compiled and numpy paths agree on every built-in scenario, realistic ones included.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import re
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.config import Scenario
from armsync.engines.state import STATE_BLOCKS, write_signals
from armsync.models.planar2 import Planar2
from armsync.result import SIGNALS, Result
from tests.conftest import with_sim

SRC = Path(__file__).resolve().parents[1] / "src" / "armsync"
EQUATIONS = Path(__file__).resolve().parents[1] / "docs" / "equations.md"
#: A source file past this many lines holds more than one concept (issue 25: ~400 lines is
#: a review signal, printed by shared/hooks/before-stop; this is the ceiling).
MAX_LINES = 600
#: The laws whose tags must appear in exactly one file.
LAW_TAGS = ("8", "10", "11", "19", "21", "22", "24", "26", "28")
#: Same source, compiled or not: the differences are round-off of a different order of
#: operations (LAPACK against closed-form 2x2, Cramer against LU), accumulated over the run.
SAME_RTOL = 1e-12
#: Horizon of the whole-run comparisons [s] (the numpy path is slow on purpose).
T_COMPARE = 2.0


def _table_rows() -> list[tuple[str, list[str]]]:
    rows = []
    for line in EQUATIONS.read_text().splitlines():
        cells = [c.strip() for c in line.split("|")]
        if len(cells) < 5 or not cells[1] or cells[1] in ("eq.", "---"):
            continue
        names = re.findall(r"`([a-z_][a-z_0-9]*(?:\.[A-Za-z_][A-Za-z_0-9]*)+)`", cells[3])
        rows.append((cells[1], names))
    return rows


def _resolve(dotted: str) -> object:
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module("armsync." + ".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise AssertionError(f"docs/equations.md names {dotted}, which does not exist")


def test_every_function_in_the_equation_map_exists_and_carries_its_tag() -> None:
    rows = _table_rows()
    assert len(rows) > 30
    checked = 0
    for eq, names in rows:
        single = re.fullmatch(r"\((\d+)\)", eq)
        for name in names:
            obj = _resolve(name)
            if single is None or not inspect.isfunction(obj):
                continue
            source = inspect.getsource(obj)
            if name.startswith(("control.", "opspace.")) and "register_jitable" in source:
                tag = re.compile(rf"#[^\n]*\({single.group(1)}\)")
                assert tag.search(source), f"{name} does not carry the tag ({single.group(1)})"
                checked += 1
    assert checked >= 12


@pytest.mark.parametrize("tag", LAW_TAGS)
def test_each_law_is_written_in_one_file(tag: str) -> None:
    pattern = re.compile(rf"#.*\({tag}\)")
    files = sorted(str(p.relative_to(SRC)) for p in SRC.rglob("*.py")
                   if pattern.search(p.read_text()))
    assert len(files) == 1, f"({tag}) is tagged in {files}"


def _imports() -> dict[str, set[str]]:
    mods = {}
    for p in SRC.rglob("*.py"):
        parts = p.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = p
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        for node in ast.walk(ast.parse(p.read_text())):
            targets = []
            if isinstance(node, ast.ImportFrom) and node.module:
                targets = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                if t in mods and t != m:
                    edges[m].add(t)
                    break
    return edges


def test_the_import_graph_has_no_circle() -> None:
    edges = _imports()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for n in edges[m]:
            if state.get(n) == 1:
                raise AssertionError("import circle: " + " -> ".join(path[path.index(n):] + [n]))
            if n not in state:
                visit(n)
        state[m] = 2
        path.pop()

    for m in sorted(edges):
        if m not in state:
            visit(m)


def test_models_and_control_import_nothing_above_them() -> None:
    above = ("armsync.simulator", "armsync.engines", "armsync.cli", "armsync.outputs",
             "armsync.controller", "armsync.fast", "armsync.analysis", "armsync.report")
    for m, targets in _imports().items():
        if m.startswith(("armsync.models.", "armsync.control.")):
            assert not [t for t in targets if t.startswith(above)], (m, targets)


def _callers(name: str) -> set[str]:
    """The source files that call a function named ``name`` (by its bare or dotted name)."""
    files = set()
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                called = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                if called == name:
                    files.add(str(path.relative_to(SRC)))
    return files


#: Where the follower side may be assembled (issue 24: once), per piece of the assembly.
ASSEMBLY = {
    "sync_law": {"control/sync.py"},  # the virtual manipulator and (21)-(28)
    "reference_law": {"control/sync.py"},  # (21)-(28) on any source's reference
    "follower_law": {"control/sync.py"},
    "nullspace_completion": {"control/sync.py"},  # a redundant follower's null space (28)
    "make_side": {"control/sync.py", "fast/pose.py"},  # the fused path: other terms only
    # the follower's, in control/sync.py; the leader's tracker, once, in the loop; the
    # model inspection of opspace_terms (analysis and the leader's numpy API)
    "opspace_from_joint": {"control/sync.py", "engines/loop.py", "opspace.py"},
}


@pytest.mark.parametrize("name", sorted(ASSEMBLY))
def test_the_follower_side_is_assembled_once(name: str) -> None:
    """A second assembly of the follower side (a new caller of its pieces) fails here."""
    assert _callers(name) == ASSEMBLY[name]


def test_no_source_file_is_over_the_ceiling() -> None:
    sizes = {str(p.relative_to(SRC)): len(p.read_text().splitlines()) for p in SRC.rglob("*.py")}
    assert {k: v for k, v in sizes.items() if v > MAX_LINES} == {}


def test_the_recorded_row_is_declared_once() -> None:
    params = list(inspect.signature(write_signals).parameters)
    assert tuple(params[1:]) == SIGNALS


def assert_same(a: Result, b: Result, rtol: float) -> None:
    assert a.status == b.status and np.array_equal(a.t, b.t)
    assert set(a.signals) == set(b.signals)
    for key in a.signals:
        assert np.array_equal(np.isnan(a[key]), np.isnan(b[key])), key
        if np.isnan(a[key]).all():  # no value at all (a recorded leader's tau_m)
            continue
        scale = max(1.0, float(np.nanmax(np.abs(a[key]))))
        diff = np.abs(a[key] - b[key])
        assert np.nanmax(diff) <= rtol * scale, key


def _backends(sc: Scenario) -> tuple[str, str]:
    from armsync.backend import resolve_backend

    return "numpy", resolve_backend(sc, "auto")


@pytest.mark.parametrize("name", armsync.scenario_names())
def test_compiled_and_numpy_paths_agree_on_every_builtin_scenario(name: str) -> None:
    """Sampled runs (every realistic one as it is) to round-off; continuous: the same RHS."""
    sc = armsync.load_scenario(name)
    slow, fast = _backends(sc)
    assert fast == "numba", f"{name} is not compiled end to end"  # n != m arms too
    mode = sc.simulation.mode
    sampled = with_sim(sc, mode="sampled", t_end=T_COMPARE)
    ref = armsync.simulate(with_sim(sampled, backend=slow))
    assert_same(ref, armsync.simulate(with_sim(sampled, backend=fast)), SAME_RTOL)
    if not isinstance(sc.follower, Planar2):  # the Pinocchio-checked twin of the URDF loop
        assert_same(ref, armsync.simulate(with_sim(sampled, backend="fused")), SAME_RTOL)
    if mode == "continuous" and fast == "numba":
        from armsync.engines.continuous import _kernels
        from armsync.engines.params import loop_args

        ref = armsync.simulate(with_sim(sc, t_end=T_COMPARE))
        (rhs_a, _), (rhs_b, _) = (_kernels(loop_args(with_sim(sc, backend=b)))
                                  for b in (slow, fast))
        for k in range(0, ref.t.size, 97):
            y = np.concatenate([ref[s][k] for s in STATE_BLOCKS])
            a, b = rhs_a(float(ref.t[k]), y, -1), rhs_b(float(ref.t[k]), y, -1)
            assert np.max(np.abs(a - b)) <= SAME_RTOL * max(1.0, float(np.max(np.abs(a))))


def test_a_stopping_run_stops_at_the_same_sample_compiled_or_not() -> None:
    """paper-approx-model folds the follower's elbow; both paths must say so identically."""
    sc = armsync.load_scenario("paper-approx-model")
    sc = with_sim(sc, mode="sampled")
    a, b = (armsync.simulate(with_sim(sc, backend=k)) for k in ("numpy", "numba"))
    assert a.status == b.status == "singular"
    assert a.failure is not None and b.failure is not None
    assert (a.failure.arm, a.failure.t_s, a.t.size) == (b.failure.arm, b.failure.t_s, b.t.size)
    assert 13.0 < a.failure.t_s < 15.0  # the continuous run stops at 14.221 s
    assert_same(a, b, 1e-9)


def test_realistic_engine_equals_the_ideal_one_with_ideal_hardware(paper: Scenario) -> None:
    """With ODE plants and ideal sensors and drives, the realistic loop is the ideal one."""
    from armsync.engines import realistic, sampled
    from armsync.progress import Ticker
    from armsync.result import empty_signals

    sc = with_sim(paper, mode="sampled", t_end=T_COMPARE)
    a, b = empty_signals(sc.simulation.n_samples, sc), empty_signals(sc.simulation.n_samples, sc)
    fa, _, _ = sampled.run(sc, a, Ticker(None, T_COMPARE))
    fb, _, _ = realistic.run(sc, b)
    assert fa == fb == sc.simulation.n_samples
    for key in SIGNALS:
        assert np.max(np.abs(a[key] - b[key])) <= SAME_RTOL * max(1.0, np.max(np.abs(a[key])))
