"""The scenario a command runs: the file or built-in, ``--set`` overrides, and options.

Every override that makes the scenario invalid is an :class:`InputError` naming the
field and the option that set it.
"""

from __future__ import annotations

import argparse
from typing import Any

from armsync.config.scenario import Scenario
from armsync.errors import InputError

#: The command-line options that set a scenario field, by the field.
OPTION_OF = {"simulation.t_end": "--t-end", "simulation.sample_rate_hz": "--rate",
             "simulation.mode": "--mode", "follower_control.law": "--follower"}


def command_scenario(args: argparse.Namespace, mode: str | None = None, rate: float | None = None,
              law: str | None = None, t_end: float | None = None) -> Scenario:
    """The scenario of ``args`` with every override applied, then validated once.

    The ``--set TABLE.FIELD=VALUE`` items of ``args.set``, then the options ``mode``,
    ``rate``, ``law`` (``--follower``) and ``t_end`` (``None``: not given) go into the raw
    table before the :class:`Scenario` is built, so that no check sees a half-applied
    command line (``--mode sampled --set follower_control.law="adaptive"``). An invalid
    field is an :class:`InputError` naming it, and the option that set it.
    """
    from armsync.config.files import from_dict, resolve

    raw = with_sets(resolve(args.scenario), args.set)
    given = {"simulation.mode": mode, "simulation.sample_rate_hz": rate,
             "follower_control.law": law, "simulation.t_end": t_end}
    for key, value in given.items():
        if value is not None:
            table, name = key.split(".")
            raw[table] = {**(raw.get(table) or {}), name: value}
    try:
        return from_dict(raw)
    except InputError as exc:
        msg = str(exc)
        named = msg.split(":", 1)[0]
        options = [option for field, option in OPTION_OF.items()
                   if given[field] is not None and field in named]
        if options:
            msg += f" (set by {' and '.join(options)} on the command line)"
        raise InputError(msg) from None


def with_sets(raw: dict[str, Any], items: list[str]) -> dict[str, Any]:
    """The raw scenario ``raw`` with the ``--set TABLE.FIELD=VALUE`` overrides ``items``."""
    import tomllib

    from armsync.studies.sweep_spec import set_key

    for item in items:
        key, eq, text = item.partition("=")
        if not eq or "." not in key.strip():
            raise InputError(f"--set {item}: expected TABLE.FIELD=VALUE, e.g. virtual.L1=2.0")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text  # a bare word: a string (drive=torque)
        set_key(raw, key.strip(), value)
    return raw
