"""The tree reads as the pipeline: each folder imports only what lies below it.

Floors, bottom up (:data:`FLOORS`): primitives, arm models, recordings, configuration,
results as data, laws, hardware, the composed loop, compilation, engines, analysis,
outputs (a run's directory and figures), studies (many runs, each saved as a run),
report, live use, the command line. A module may import a module of
its own floor or of one below, never one above; the imports between modules (at module
level or inside functions) form no circle; no private name crosses a module; the top of
``src/armsync`` holds at most a dozen modules.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "armsync"

#: Folders (and top-level modules) by floor, bottom up.
FLOORS: tuple[tuple[str, ...], ...] = (
    ("_version", "errors", "linalg", "atomic", "moved", "records"),
    ("models",),
    ("recording",),
    ("config", "scenarios"),
    ("results",),
    ("control",),
    ("hardware",),
    ("loop",),
    ("fast",),
    ("engines",),
    ("analysis",),
    ("outputs",),
    ("studies", "sweeps"),
    ("report",),
    ("live",),
    ("cli",),
    ("entry", "__main__", "__init__"),
)
FLOOR = {part: i for i, parts in enumerate(FLOORS) for part in parts}


def _name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in sorted(SRC.rglob("*.py"))}


def _target(module: str, names: list[str]) -> list[str]:
    """The armsync modules an import statement loads (``from m import sub`` loads m.sub)."""
    subs = [f"{module}.{n}" for n in names if f"{module}.{n}" in MODULES]
    return subs or [module]


def _imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """``(line, module, names)`` of every armsync import in ``path``, anywhere in it."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] == "armsync":
            found.append((node.lineno, node.module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name, []) for a in node.names
                      if a.name.split(".")[0] == "armsync"]
    return found


def _floor(module: str) -> int:
    """A module's floor: its folder's (a ``__main__`` runs the entry point: the top)."""
    parts = module.split(".")
    if len(parts) == 1 or parts[-1] == "__main__":
        return FLOOR["__main__"]
    return FLOOR[parts[1]]


def test_every_module_has_a_floor() -> None:
    missing = sorted({m.split(".")[1] for m in MODULES if "." in m} - set(FLOOR))
    assert not missing, f"modules or folders on no floor of FLOORS: {missing}"


def test_at_most_a_dozen_modules_at_the_top() -> None:
    top = sorted(p.name for p in SRC.glob("*.py"))
    assert len(top) <= 12, top


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_runs_up_a_floor(module: str) -> None:
    up = []
    for line, target, names in _imports(MODULES[module]):
        for t in _target(target, names):
            if t != "armsync" and _floor(t) > _floor(module):
                up.append(f"{MODULES[module].name}:{line} imports {t} "
                          f"(floor {_floor(t)} > {_floor(module)})")
            if t == "armsync" and module != "armsync" and _floor(module) < FLOOR["entry"]:
                up.append(f"{MODULES[module].name}:{line} imports the armsync package "
                          f"(name the module the object lives in)")
    assert not up, "\n".join(up)


def test_no_circle_between_modules() -> None:
    graph = {m: {t for _, target, names in _imports(p) for t in _target(target, names)
                 if t in MODULES and t != m}
             for m, p in MODULES.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state:
                circle = visit(t)
                if circle:
                    return circle
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            circle = visit(m)
            assert circle is None, " -> ".join(circle)


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_name_crosses_a_module(module: str) -> None:
    path = MODULES[module]
    tree = ast.parse(path.read_text())
    bad = []
    aliases: set[str] = set()  # local names bound to armsync modules
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and \
                node.module.split(".")[0] == "armsync":
            for a in node.names:
                if f"{node.module}.{a.name}" in MODULES:
                    aliases.add(a.asname or a.name)
                elif _private(a.name) and node.module != "armsync._version":
                    bad.append(f"{path.name}:{node.lineno} imports {node.module}.{a.name}")
            if any(_private(p) for p in node.module.split(".")[1:]) and \
                    node.module != "armsync._version":
                bad.append(f"{path.name}:{node.lineno} imports the private module "
                           f"{node.module}")
        elif isinstance(node, ast.Import):
            aliases |= {a.asname for a in node.names if a.asname and
                        a.name.split(".")[0] == "armsync"}
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and \
                node.value.id in aliases and _private(node.attr):
            bad.append(f"{path.name}:{node.lineno} uses {node.value.id}.{node.attr}")
    assert not bad, "\n".join(bad)


def test_an_old_module_path_still_imports_the_moved_module_and_warns() -> None:
    import importlib
    import sys

    for old, new in (("armsync.simulator", "armsync.engines.simulator"),
                     ("armsync.controller", "armsync.live.controller"),
                     ("armsync.config_leader", "armsync.config.leader")):
        sys.modules.pop(old, None)
        with pytest.warns(DeprecationWarning, match=f"{old} moved to {new}"):
            module = importlib.import_module(old)
        assert module is importlib.import_module(new)
    from armsync.moved import MOVED

    assert all(not old.startswith(f"{new}.") for old, new in MOVED.items())
    assert all(new in {m for m in MODULES} for new in MOVED.values()), "a target is gone"
