"""The scenario a command runs: the file or built-in, ``--set`` overrides, and options.

Every override that makes the scenario invalid is an :class:`InputError` naming the
field and the option that set it.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from armsync.config import Scenario
from armsync.errors import InputError

_OPTION_OF = {"simulation.t_end": "--t-end", "simulation.sample_rate_hz": "--rate",
              "simulation.mode": "--mode", "follower_control.law": "--follower"}


def _with_overrides(sc: Scenario, mode: str | None, rate: float | None,
                    law: str | None = None, t_end: float | None = None) -> Scenario:
    """``sc`` with the command-line overrides; an invalid one is an :class:`InputError`."""
    try:
        return _overridden(sc, mode, rate, law, t_end)
    except ValueError as exc:
        msg = str(exc)
        given = {"simulation.t_end": t_end, "simulation.sample_rate_hz": rate,
                 "simulation.mode": mode, "follower_control.law": law}
        named = msg.split(":", 1)[0]
        options = [option for field, option in _OPTION_OF.items()
                   if given[field] is not None and field in named]
        if options:
            msg += f" (set by {' and '.join(options)} on the command line)"
        raise InputError(msg) from None


def _scenario(args: argparse.Namespace) -> Scenario:
    """The scenario of ``args``, with its ``--set TABLE.FIELD=VALUE`` overrides."""
    from armsync.scenario import from_dict, resolve

    return from_dict(with_sets(resolve(args.scenario), args.set))


def with_sets(raw: dict[str, Any], items: list[str]) -> dict[str, Any]:
    """The raw scenario ``raw`` with the ``--set TABLE.FIELD=VALUE`` overrides ``items``."""
    import tomllib

    from armsync.sweep_spec import _set

    for item in items:
        key, eq, text = item.partition("=")
        if not eq or "." not in key.strip():
            raise InputError(f"--set {item}: expected TABLE.FIELD=VALUE, e.g. virtual.L1=2.0")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text  # a bare word: a string (drive=torque)
        _set(raw, key.strip(), value)
    return raw


def _overridden(sc: Scenario, mode: str | None, rate: float | None, law: str | None,
                t_end: float | None) -> Scenario:
    if law is not None:
        sc = dataclasses.replace(sc, follower_control=dataclasses.replace(
            sc.follower_control, law=law))  # type: ignore[arg-type]
    sim = sc.simulation
    if mode is not None:
        sim = dataclasses.replace(sim, mode=mode)  # type: ignore[arg-type]
    if rate is not None:
        sim = dataclasses.replace(sim, sample_rate_hz=rate)
    if t_end is not None:
        sim = dataclasses.replace(sim, t_end=t_end)
    return dataclasses.replace(sc, simulation=sim)
