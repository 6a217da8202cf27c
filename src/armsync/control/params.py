"""Named parameter and state records of the laws (numpy structured records).

A record is one element of a structured array: numpy reads its fields by name
(``P["L1"]``) and so does numba, which compiles the same field access. This is how
gains and options travel to the compiled loops: by name, never at numeric offsets.
Records are built once per scenario; the laws of :mod:`armsync.control` only read them.
"""

from __future__ import annotations

import math

import numpy as np

from armsync.config import Scenario
from armsync.control.follower import LAW_CODES, reach_annulus


def follower_dtype(n: int) -> np.dtype:
    """Fields of the follower side: virtual gains, follower gains, options."""
    mat = ("f8", (n, n))
    return np.dtype([("L1", *mat), ("L2", *mat), ("K_p", *mat), ("K_d", *mat),
                     ("Lambda", *mat), ("use_F", "b1"), ("law", "i8"),
                     ("dls_threshold", "f8"), ("r_lo", "f8"), ("r_hi", "f8")])


def leader_dtype(n: int) -> np.dtype:
    """Fields of the leader side: tracker gains and the trapezoidal path."""
    mat = ("f8", (n, n))
    return np.dtype([("K_p", *mat), ("K_d", *mat), ("x_start", "f8", (n,)),
                     ("unit", "f8", (n,)), ("length", "f8"), ("v", "f8"), ("a", "f8"),
                     ("t_c", "f8"), ("t_f", "f8")])


def state_dtype(n: int) -> np.dtype:
    """The virtual manipulator's discrete-time state: ``q_v``, ``z``, their rates, time."""
    return np.dtype([("q_v", "f8", (n,)), ("z", "f8", (n,)), ("dq_v", "f8", (n,)),
                     ("dz", "f8", (n,)), ("t_last", "f8"), ("started", "b1")])


def follower_params(sc: Scenario) -> np.ndarray:
    """The follower-side record of ``sc`` (a structured array of one element)."""
    fc, n = sc.follower_control, sc.leader.n
    P = np.zeros(1, follower_dtype(n))
    P["L1"], P["L2"] = sc.virtual.L1, sc.virtual.L2
    P["K_p"], P["K_d"], P["Lambda"] = fc.K_p, fc.K_d, fc.Lambda
    P["use_F"] = fc.friction_model == "model"
    P["law"] = LAW_CODES[fc.law]
    P["dls_threshold"] = sc.safety.dls_threshold
    P["r_lo"], P["r_hi"] = reach_annulus(sc.follower, sc.safety.workspace_margin)
    return P


def leader_params(sc: Scenario) -> np.ndarray:
    """The leader-side record of ``sc``: tracker gains and path."""
    p, n = sc.path, sc.leader.n
    P = np.zeros(1, leader_dtype(n))
    P["K_p"], P["K_d"] = sc.leader_control.K_p, sc.leader_control.K_d
    P["x_start"] = p.x_start
    P["unit"] = (np.asarray(p.x_end) - np.asarray(p.x_start)) / p.length
    P["length"], P["v"], P["a"] = p.length, p.cruise_speed, p.acceleration
    P["t_c"], P["t_f"] = p.t_c, p.t_f
    return P


def initial_virtual_state(n: int, q_v: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A fresh state record: ``(q_v, z)`` given, not started (no Euler step yet)."""
    S = np.zeros(1, state_dtype(n))
    S["q_v"], S["z"] = q_v, z
    S["t_last"] = math.nan
    return S
