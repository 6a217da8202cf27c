"""One law in one place: the code matches its equation map, and every engine computes the same.

- every function named in docs/equations.md exists and carries the tag of its row;
- the tags of the laws live in one file each (no second copy of a law), and no code outside
  ``control/`` re-derives a tagged law untagged: no expression of a law line's shape with
  the law's gains in place, no law output (``dy_v``, ``e_v``, ...) computed by arithmetic;
- the import graph has no circle and no source file is much over 400 lines;
- the compiled and numpy paths agree on every built-in scenario, realistic ones included.
"""

from __future__ import annotations

import ast
import functools
import importlib
import inspect
import io
import re
import tokenize
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import armsync
from armsync.config import Scenario
from armsync.loop.state import STATE_BLOCKS, write_signals
from armsync.models.planar2 import Planar2
from armsync.results.result import SIGNALS, Result
from tests.conftest import with_sim

SRC = Path(__file__).resolve().parents[1] / "src" / "armsync"
EQUATIONS = Path(__file__).resolve().parents[1] / "docs" / "equations.md"
#: A source file past this many lines holds more than one concept (issue 25: ~400 lines is
#: a review signal, printed by shared/hooks/before-stop; this is the ceiling).
MAX_LINES = 600
#: The laws whose tags must appear in exactly one file.
LAW_TAGS = ("8", "10", "11", "19", "21", "22", "24", "26", "28")
#: The laws' gains by the names the law functions and their callers give them (a parameter,
#: an attribute ``fc.Lambda``, a record field ``P["Lambda"]``).
GAINS = {"Lam": "Lambda", "Lambda": "Lambda", "L1": "L1", "L2": "L2", "K_p": "K_p",
         "K_d": "K_d"}
#: The array helpers (armsync.linalg, numpy) the laws are written in, as the operators they are.
BINARY_CALLS = {"add": "+", "sub": "-", "mv": "@", "mm": "@", "scale": "*", "dot": "@",
                "matmul": "@", "subtract": "-", "multiply": "*"}
OPERATORS = {ast.Add: "+", ast.Sub: "-", ast.MatMult: "@", ast.Mult: "*"}
#: An expression as a tree: ``(operator, operand, ...)``, ``("gain", name)`` or LEAF.
Shape = tuple[Any, ...]
#: Any operand without a gain in it: a signal, whatever the caller computes it from.
LEAF: Shape = ("leaf",)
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


@functools.cache
def _tree(path: Path) -> ast.Module:
    """``path`` parsed once for all the tests here."""
    return ast.parse(path.read_text())


def _field(node: ast.AST) -> str | None:
    """``x`` of ``x``, ``a.x`` and ``a["x"]``."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant):
        return node.slice.value if isinstance(node.slice.value, str) else None
    return None


def _shape(node: ast.AST) -> Shape:
    """The expression as a tree of operators on gains and leaves, ``sub(a, mv(K, b))`` as
    ``a - K @ b``: the same shape whether written with armsync.linalg or numpy."""
    if isinstance(node, ast.BinOp) and type(node.op) in OPERATORS:
        return _product(OPERATORS[type(node.op)], _shape(node.left), _shape(node.right))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return ("neg", _shape(node.operand))
    if isinstance(node, ast.Call):
        called, args = _field(node.func), node.args
        if called == "neg" and len(args) == 1:
            return ("neg", _shape(args[0]))
        if called in BINARY_CALLS and len(args) == 2:
            return _product(BINARY_CALLS[called], _shape(args[0]), _shape(args[1]))
        if called == "dot" and isinstance(node.func, ast.Attribute) and len(args) == 1:
            return _product("@", _shape(node.func.value), _shape(args[0]))  # A.dot(x)
        return LEAF
    gain = GAINS.get(_field(node) or "")
    return ("gain", gain) if gain else LEAF


def _product(op: str, a: Shape, b: Shape) -> Shape:
    """``(op, a, b)``, a minus sign of a factor in front: ``-L1 @ e`` as ``-(L1 @ e)``."""
    if op in ("@", "*") and "neg" in (a[0], b[0]):
        return ("neg", _product(op, a[1] if a[0] == "neg" else a, b[1] if b[0] == "neg" else b))
    return (op, a, b)


def _children(s: Shape) -> list[Shape]:
    return [] if s[0] == "gain" else [c for c in s[1:] if isinstance(c, tuple)]


def _has_gain(s: Shape) -> bool:
    return s[0] == "gain" or any(_has_gain(c) for c in _children(s))


def _gains_only(s: Shape) -> Shape:
    """``s`` with every operand that holds no gain made a leaf."""
    if not _has_gain(s):
        return LEAF
    return s if s[0] == "gain" else (s[0], *(_gains_only(c) for c in _children(s)))


def _binary_ops(s: Shape) -> int:
    return int(s[0] in OPERATORS.values()) + sum(_binary_ops(c) for c in _children(s))


def _subtrees(s: Shape) -> Iterator[Shape]:
    yield s
    for c in _children(s):
        yield from _subtrees(c)


def _matches(pattern: Shape, s: Shape) -> bool:
    """``s`` has ``pattern``'s operators and gains where it has them (``+`` commutes)."""
    if pattern == LEAF:
        return True
    if pattern[0] == "gain" or s[0] != pattern[0] or len(s) != len(pattern):
        return pattern == s
    if all(_matches(p, c) for p, c in zip(pattern[1:], s[1:], strict=True)):
        return True
    return pattern[0] == "+" and _matches(pattern[1], s[2]) and _matches(pattern[2], s[1])


def _law_statements(path: Path) -> Iterator[tuple[ast.stmt, set[str]]]:
    """The statements of ``path`` whose lines carry a comment tagged with a law of LAW_TAGS."""
    text = path.read_text()
    tagged: dict[int, set[str]] = {}
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.COMMENT:
            tags = set(re.findall(r"\((\d+)\)", tok.string)) & set(LAW_TAGS)
            if tags:
                tagged[tok.start[0]] = tags
    for st in ast.walk(ast.parse(text)):
        if isinstance(st, (ast.Assign, ast.AnnAssign, ast.Return)) and st.value is not None:
            tags = set().union(*(tagged.get(i, set())
                                 for i in range(st.lineno, (st.end_lineno or st.lineno) + 1)))
            if tags:
                yield st, tags


def _targets(st: ast.stmt) -> list[ast.expr]:
    if isinstance(st, ast.Assign):
        return [n for t in st.targets for n in ast.walk(t) if isinstance(n, ast.expr)]
    if isinstance(st, (ast.AnnAssign, ast.AugAssign)):
        return [st.target]
    return []


@functools.cache
def _laws() -> tuple[dict[Shape, set[str]], set[str]]:
    """``(shapes, outputs)`` of the tagged law lines in control/.

    ``shapes``: each part of a law line with its gains in place and at least two operators
    (``a - Lambda @ b`` of (22) and (24), ``(L1 @ L1 - L2) @ e_v`` of (24), ...), mapped to
    the law's tags; ``outputs``: the names the law lines assign (``e``, ``s``: too short
    to tell, left out).
    """
    shapes: dict[Shape, set[str]] = {}
    outputs = set()
    for path in sorted((SRC / "control").rglob("*.py")):
        for st, tags in _law_statements(path):
            assert st.value is not None
            for part in _subtrees(_gains_only(_shape(st.value))):
                if _binary_ops(part) >= 2:
                    shapes.setdefault(part, set()).update(tags)
            outputs |= {n.id for n in _targets(st) if isinstance(n, ast.Name) and len(n.id) > 2}
    return shapes, outputs


def _law_copies(tree: ast.Module) -> list[str]:
    """Where ``tree`` writes a law again: an expression of a law line's shape, or a law's
    output computed by arithmetic (a law output comes from its law function or the record)."""
    shapes, outputs = _laws()
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.BinOp, ast.UnaryOp, ast.Call)):
            s = _shape(node)
            tags = sorted({t for p, ts in shapes.items() if _matches(p, s) for t in ts})
            if tags:
                found.append(f"line {node.lineno}: the shape of ({'), ('.join(tags)})")
        if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)) and (
                node.value is not None and _shape(node.value) != LEAF):
            for name in {_field(t) for t in _targets(node)} & outputs:
                found.append(f"line {node.lineno}: {name} computed by arithmetic")
    return found


def test_no_law_is_re_derived_outside_control() -> None:
    """Tags alone miss an untagged copy; the law's shape and its outputs' names do not."""
    copies = {str(p.relative_to(SRC)): _law_copies(_tree(p))
              for p in sorted(SRC.rglob("*.py")) if p.parent.name != "control"}
    assert {k: v for k, v in copies.items() if v} == {}


def _copies_in(source: str) -> list[str]:
    return sorted(_law_copies(ast.parse(source)))


def test_the_re_derivation_check_sees_the_copy_it_was_written_for() -> None:
    """analysis/lyapunov.py once rebuilt (22)-(24) from the record; now it calls the law."""
    shapes, outputs = _laws()
    assert {t for ts in shapes.values() for t in ts} == {"19", "22", "24", "28"}
    assert {"dy_v", "ddy_v", "e_v", "dx_v", "dq_v", "tau_x"} <= outputs
    assert _copies_in(
        'dy_v = result["dx"] - s  # the reference velocity, from the recorded s of Eq. 26\n'
        "dq_r, ddq_r = joint_reference(op.J_inv, dJ, dy_v[k],\n"
        '                              a_ref - fc.Lambda @ (result["dx"][k] - dxv_k))\n'
    ) == ["line 1: dy_v computed by arithmetic", "line 3: the shape of (22), (24)"]
    assert _copies_in("u = x - P['Lambda'].dot(e)\nv = x - np.dot(Lam, e)\n") == [
        "line 1: the shape of (22), (24)", "line 2: the shape of (22), (24)"]
    assert _copies_in("a = add(mv(mm(L1, L2), z), mv(sub(mm(sc.virtual.L1, L1), L2), e_v))\n"
                      ) == ["line 1: the shape of (24)"] * 4  # all, two terms, L1^2 - L2
    assert _copies_in("dx = -L1 @ e_v - L2 @ z\ntau = a - K_d @ s - K_p @ e\n") == [
        "line 1: the shape of (19)", "line 2: the shape of (28)", "line 2: the shape of (28)"]
    assert _copies_in(  # a law's caller, and the terms of (14) and (30)
        "dy_v, ddy_v = reference_law(P, x_v, dx_v, a_ref, x, dx, J, M_x, C_x, F_x, g_x)[3:]\n"
        "dV = -ek @ fc.K_p @ fc.Lambda @ ek - sk @ M_x @ L1 @ (dx_m - v_ff)\n"
        "dV_v = -_quad(L1 - 0.5 * np.eye(n), e_v, e_v) - 0.5 * _quad(L1, z, e_v)\n") == []


def _imports() -> dict[str, set[str]]:
    mods = {}
    for p in SRC.rglob("*.py"):
        parts = p.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = p
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        for node in ast.walk(_tree(p)):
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
    above = ("armsync.engines.simulator", "armsync.engines", "armsync.cli", "armsync.outputs",
             "armsync.live.controller", "armsync.fast", "armsync.analysis", "armsync.report")
    for m, targets in _imports().items():
        if m.startswith(("armsync.models.", "armsync.control.")):
            assert not [t for t in targets if t.startswith(above)], (m, targets)


def _callers(name: str) -> set[str]:
    """The source files that call a function named ``name`` (by its bare or dotted name)."""
    files = set()
    for path in SRC.rglob("*.py"):
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.Call):
                f = node.func
                called = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                if called == name:
                    files.add(str(path.relative_to(SRC)))
    return files


#: Where the follower side may be assembled (issue 24: once), per piece of the assembly.
ASSEMBLY = {
    "sync_law": {"control/sync.py"},  # the virtual manipulator and (21)-(28)
    # (21)-(28) on any source's reference; the Lyapunov analysis re-evaluates the run's
    # reference (22)-(24) with it (no torque sent)
    "reference_law": {"control/sync.py", "analysis/lyapunov.py"},
    "follower_law": {"control/sync.py"},
    "nullspace_completion": {"control/sync.py"},  # a redundant follower's null space (28)
    "make_side": {"control/sync.py", "fast/pose.py"},  # the fused path: other terms only
    # the follower's, in control/sync.py; the leader's tracker, once, in the loop; the
    # model inspection of opspace_terms (analysis and the leader's numpy API)
    "opspace_from_joint": {"control/sync.py", "loop/compose.py", "models/opspace.py"},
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
    from armsync.fast.backend import resolve_backend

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
    from armsync.engines.progress import Ticker
    from armsync.results.result import empty_signals

    sc = with_sim(paper, mode="sampled", t_end=T_COMPARE)
    a, b = empty_signals(sc.simulation.n_samples, sc), empty_signals(sc.simulation.n_samples, sc)
    fa, _, _ = sampled.run(sc, a, Ticker(None, T_COMPARE))
    fb, _, _ = realistic.run(sc, b)
    assert fa == fb == sc.simulation.n_samples
    for key in SIGNALS:
        assert np.max(np.abs(a[key] - b[key])) <= SAME_RTOL * max(1.0, np.max(np.abs(a[key])))
