"""Scenario files (TOML) and the built-in scenarios.

A scenario file has the tables ``[leader]``, ``[follower]`` (two-link arm parameters
by the paper's names), ``[path]``, ``[leader_control]``, ``[virtual]``,
``[follower_control]``, ``[initial]`` and ``[simulation]``, and the keys ``name`` and
``description``. ``base = "paper"`` starts from a built-in scenario and overrides only
what the file sets. Every key is checked: an unknown one is an error naming it.
``armsync scenarios --show paper`` prints a complete file to start from.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from armsync.config.hardware import ActuatorSettings, PlantSettings, SafetySettings, SensorSettings
from armsync.config.leader import (
    anchor_recording,
    recorded_defaults,
    recorded_leader,
    split_leader,
)
from armsync.config.link import LinkSettings
from armsync.config.mapping import WorkspaceMap
from armsync.config.scenario import (
    FollowerGains,
    InitialState,
    LeaderGains,
    Scenario,
    SimSettings,
    VirtualGains,
)
from armsync.errors import InputError
from armsync.models.base import coordinate_count
from armsync.models.path import TrapezoidalPath
from armsync.models.planar2 import Planar2

#: Arm model classes by the ``model`` key of a ``[leader]``/``[follower]`` table.
ARM_KINDS: dict[str, type] = {"planar2": Planar2}
#: The model kinds, and the optional extra that provides each beyond the core.
KIND_EXTRAS = {"planar2": None, "urdf": "urdf"}


def _arm_kind(table: str, kind: str) -> type:
    """The class of ``model = kind``; ``urdf`` is loaded on first use (it needs Pinocchio)."""
    if kind not in KIND_EXTRAS:
        raise ScenarioError(f"{table}.model: expected one of {', '.join(KIND_EXTRAS)}, "
                            f"got {kind!r}")
    if kind == "urdf" and "urdf" not in ARM_KINDS:
        try:
            from armsync.models.pinocchio_arm import PinocchioArm
        except ModuleNotFoundError as exc:
            raise ScenarioError(f"{table}.model: 'urdf' needs the optional extra: pip install "
                                f"'armsync[urdf]' ({exc})") from None
        ARM_KINDS["urdf"] = PinocchioArm
    return ARM_KINDS[kind]


_TOP_KEYS = {"name", "description", "base"}
TABLES: dict[str, type] = {
    "leader": Planar2, "follower": Planar2, "path": TrapezoidalPath,
    "leader_control": LeaderGains, "virtual": VirtualGains,
    "follower_control": FollowerGains, "initial": InitialState, "simulation": SimSettings,
    "plant": PlantSettings, "sensors": SensorSettings, "actuators": ActuatorSettings,
    "safety": SafetySettings, "link": LinkSettings,
    "mapping": WorkspaceMap,
}
#: Fields of the config classes that are derived, not set from files.
_HIDDEN = {"coeffs", "n"}
_ARM_TABLES = ("leader", "follower")


class ScenarioError(InputError):
    """An invalid scenario file or value; the message names the field."""


def scenario_names() -> list[str]:
    """Names of the built-in scenarios."""
    files = resources.files("armsync.scenarios").iterdir()
    return sorted(f.name.removesuffix(".toml") for f in files if f.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """The TOML text of the built-in scenario ``name``."""
    if name not in scenario_names():
        raise ScenarioError(f"unknown scenario {name!r}; built-in: {', '.join(scenario_names())}")
    return resources.files("armsync.scenarios").joinpath(f"{name}.toml").read_text("utf-8")


def _read(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    path = Path(name_or_path)
    if isinstance(name_or_path, str) and name_or_path in scenario_names():
        text, origin = builtin_text(name_or_path), f"built-in scenario {name_or_path!r}"
    elif path.is_file():
        origin = str(path)
        try:
            text = path.read_text("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioError(f"{origin}: not a UTF-8 text file (byte {exc.start} is "
                                f"{exc.object[exc.start]:#04x}); a scenario is TOML text") from None
        except OSError as exc:
            raise ScenarioError(f"{origin}: cannot be read: {exc.strerror}") from None
    else:
        raise ScenarioError(f"scenario {str(name_or_path)!r} is neither a built-in "
                            f"({', '.join(scenario_names())}) nor a file")
    try:
        return tomllib.loads(text), origin
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin}: invalid TOML: {exc}") from None


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = value
    return out


def resolve(name_or_path: str | Path, _seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """The raw scenario table of a file or built-in, with its ``base`` chain merged in."""
    raw, origin = _read(name_or_path)
    builtin = isinstance(name_or_path, str) and name_or_path in scenario_names()
    raw = anchor_recording(raw, Path(str(resources.files("armsync.scenarios"))) if builtin
                           else Path(name_or_path).resolve().parent)
    base = raw.pop("base", None)
    if base is None:
        return raw
    if not isinstance(base, str):
        raise ScenarioError(f"{origin}: base: expected the name of a scenario")
    here = str(name_or_path)
    if here not in scenario_names():  # a file: its own path, and a base file relative to it
        here = str(Path(here).resolve())
        if base not in scenario_names():
            named, base = base, str((Path(here).parent / base).resolve())
            if not Path(base).is_file():
                close = difflib.get_close_matches(named, scenario_names(), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise ScenarioError(f"{origin}: base: {named!r} is neither a built-in "
                                    f"scenario ({', '.join(scenario_names())}) nor a file "
                                    f"(looked for {base}){hint}")
    if base in _seen or base == here:
        raise ScenarioError(f"{origin}: base: circular reference through {base!r}")
    return _merge(resolve(base, (*_seen, here)), raw)


def _fields(cls: type) -> dict[str, dataclasses.Field[Any]]:
    return {f.name: f for f in dataclasses.fields(cls) if f.name not in _HIDDEN and f.init}


def arm_class(table: str, values: dict[str, Any]) -> tuple[type, dict[str, Any]]:
    """The arm class of a scenario table ``[leader]``/``[follower]`` and its keyword arguments."""
    values = dict(values)
    kind = values.pop("model", "planar2")
    cls = _arm_kind(table, kind)
    if kind == "urdf":  # TOML lists to the tuples the dataclass documents
        for key in ("base_gravity", "q_seed", "orientation_reference"):
            if isinstance(values.get(key), list):
                values[key] = tuple(values[key])
    return cls, values


def from_dict(raw: dict[str, Any]) -> Scenario:
    """Build and validate a :class:`Scenario` from a (merged) scenario table.

    Raises
    ------
    ScenarioError
        Naming the first offending field.
    """
    unknown = set(raw) - _TOP_KEYS - set(TABLES)
    if unknown:
        raise ScenarioError(f"{sorted(unknown)[0]}: unknown key; expected one of "
                            f"{', '.join(sorted((_TOP_KEYS - {'base'}) | set(TABLES)))}")
    for key in ("name", "description"):
        if key in raw and not isinstance(raw[key], str):
            raise ScenarioError(f"{key}: expected a string")
    parts: dict[str, Any] = {}
    recording, rec_table = None, None
    try:
        for table, cls in TABLES.items():
            values = raw.get(table, {})
            if not isinstance(values, dict):
                raise ScenarioError(f"{table}: expected a table")
            if table == "leader":
                values, rec_table = split_leader(values)
            elif recording is not None:
                values = recorded_defaults(table, values, recording, parts["leader"])
            if table in _ARM_TABLES:
                cls, values = arm_class(table, values)
            elif "n" in {f.name for f in dataclasses.fields(cls)}:
                values = {**values, "n": coordinate_count(parts["leader"])}  # sized m
            allowed = _fields(cls)
            for key in values:
                if key not in allowed and key != "n":
                    raise ScenarioError(f"{table}.{key}: unknown key; expected one of "
                                        f"{', '.join(allowed)}")
            missing = [k for k, f in allowed.items()
                       if k not in values and f.default is dataclasses.MISSING
                       and f.default_factory is dataclasses.MISSING]
            values = {k: v for k, v in values.items() if k in allowed or k == "n"}
            if missing:
                raise ScenarioError(f"{table}.{missing[0]}: missing")
            try:
                parts[table] = cls(**values)
            except TypeError as exc:
                raise ScenarioError(f"{table}: {exc}") from None
            except ValueError as exc:
                msg = str(exc)
                if msg.startswith("Planar2."):  # name the arm, not the class
                    msg = f"{table}." + msg.removeprefix("Planar2.")
                elif table in _ARM_TABLES and not msg.startswith(table):
                    msg = f"{table}.{msg}"
                raise ScenarioError(msg) from None
            if table == "leader" and rec_table is not None:
                recording = recorded_leader(rec_table, parts["leader"])
        return Scenario(name=raw.get("name", "unnamed"), description=raw.get("description", ""),
                        recording=recording, **parts)
    except ScenarioError:
        raise
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name, or a scenario file by path, and validate it."""
    return from_dict(resolve(name_or_path))


def _plain(value: Any) -> Any:
    """``value`` as TOML-ready Python: records as tables, arrays as lists, no ``None``."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def to_toml(sc: Scenario) -> str:
    """A complete scenario file reproducing ``sc`` (every field written out, by tomli-w).

    TOML has no null: a field that is ``None`` is omitted and takes its default.
    """
    import tomli_w

    doc: dict[str, Any] = {"name": sc.name, "description": sc.description}
    for table, cls in TABLES.items():
        obj = getattr(sc, table)
        values: dict[str, Any] = {}
        if table in _ARM_TABLES:
            cls = type(obj)
            values["model"] = cls.kind
        values.update({key: getattr(obj, key) for key in _fields(cls)})
        if table == "leader" and sc.recording is not None:
            values.update(source="recorded", recording=sc.recording.table())
        doc[table] = _plain(values)
    return tomli_w.dumps(doc, multiline_strings=True)
