"""Named parameter and state records of the laws (numpy structured records).

A record is one element of a structured array: numpy reads its fields by name
(``P["L1"]``) and so does numba, which compiles the same field access. This is how
gains and options travel to the compiled loops: by name, never at numeric offsets.
Records are built once per scenario; the laws of :mod:`armsync.control` only read them.
"""

from __future__ import annotations

import math

import numpy as np

from armsync.config.control import FEEDFORWARD
from armsync.config.scenario import Scenario
from armsync.control.follower import LAW_CODES, reach_annulus
from armsync.models.base import coordinate_count
from armsync.models.mapping import map_fields
from armsync.models.planar2 import Planar2
from armsync.models.planar2_plant import PARAMETERS
from armsync.records import new_records


def follower_dtype(n: int, p: int, n_f: int | None = None) -> np.dtype:
    """Fields of the follower side: virtual gains, follower gains, options, adaptation, map.

    ``n`` is the number of operational coordinates ``m``, ``n_f`` the follower's joints
    (default ``n``: the null-space posture of a redundant follower), ``p`` the number of
    the follower's dynamic parameters (the adaptive law's).
    """
    mat = ("f8", (n, n))
    n_f = n if n_f is None else n_f
    return np.dtype([("L1", *mat), ("L2", *mat), ("K_p", *mat), ("K_d", *mat),
                     ("Lambda", *mat), ("use_F", "b1"), ("law", "i8"), ("ref_law", "i8"),
                     ("dls_threshold", "f8"), ("r_lo", "f8"), ("r_hi", "f8"),
                     ("theta0", "f8", (p,)), ("theta_lo", "f8", (p,)),
                     ("theta_hi", "f8", (p,)), ("Gamma", "f8", (p, p)), ("sigma", "f8"),
                     ("dead_zone", "f8"), *map_fields(n), ("pinv_damping", "f8"),
                     ("v_ns_gain", "f8"), ("posture", "f8", (n_f,)), ("ns_K", "f8"),
                     ("ns_D", "f8")])


def leader_dtype(n: int) -> np.dtype:
    """Fields of the leader side: tracker gains and the trapezoidal path."""
    mat = ("f8", (n, n))
    return np.dtype([("K_p", *mat), ("K_d", *mat), ("x_start", "f8", (n,)),
                     ("unit", "f8", (n,)), ("length", "f8"), ("v", "f8"), ("a", "f8"),
                     ("t_c", "f8"), ("t_f", "f8")])


def state_dtype(n: int, p: int, m: int | None = None) -> np.dtype:
    """The controller's discrete-time state: ``q_v``, ``z``, ``theta``, rates, time.

    ``n`` is the leader's joints, ``m`` the coordinates (default ``n``); ``theta`` is the
    adaptive law's estimate; ``t_last`` the time of the last sample.
    """
    m = n if m is None else m
    return np.dtype([("q_v", "f8", (n,)), ("z", "f8", (m,)), ("dq_v", "f8", (n,)),
                     ("dz", "f8", (m,)), ("theta", "f8", (p,)), ("dtheta", "f8", (p,)),
                     ("t_last", "f8"), ("started", "b1")])


#: Groups of dynamic parameters (``AdaptationSettings.gamma`` may give one rate each).
INERTIA, GRAVITY, FRICTION = 0, 1, 2
#: The group of each of Pinocchio's ten parameters of a body (m, m c, I).
_BODY_GROUPS = (GRAVITY,) * 4 + (INERTIA,) * 6


def dynamic_parameters(model: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(theta_0, group, coulomb)`` of the model's dynamic parameters.

    ``group``: :data:`INERTIA`, :data:`GRAVITY` or :data:`FRICTION` per parameter;
    ``coulomb``: which are Coulomb levels. A model without a regressor gives one zero.
    """
    get = getattr(model, "dynamic_parameters", None)
    if get is None:
        return np.zeros(1), np.zeros(1, int), np.zeros(1, bool)
    theta0 = np.asarray(get(), dtype=float)
    if isinstance(model, Planar2):
        group = [GRAVITY if n.startswith("G") else FRICTION if n.startswith("F") else INERTIA
                 for n in PARAMETERS]
        return theta0, np.array(group), np.array([n.startswith("F_c") for n in PARAMETERS])
    return (theta0, np.array(_BODY_GROUPS * (theta0.size // 10)),
            np.zeros(theta0.size, bool))


def follower_params(sc: Scenario) -> np.ndarray:
    """The follower-side record of ``sc`` (a structured array of one element).

    The adaptive law's ``theta_0`` is the controller's model
    (:attr:`Scenario.controller_follower`).
    """
    fc, n, n_f = sc.follower_control, coordinate_count(sc.leader), sc.follower.n
    theta0, group, coulomb = dynamic_parameters(sc.controller_follower)
    P = new_records(follower_dtype(n, theta0.size, n_f))
    P["L1"], P["L2"] = sc.virtual.L1, sc.virtual.L2
    P["K_p"], P["K_d"], P["Lambda"] = fc.K_p, fc.K_d, fc.Lambda
    P["use_F"] = fc.friction_model == "model"
    P["law"] = LAW_CODES[fc.law]
    ad = fc.adaptation
    P["ref_law"] = LAW_CODES[FEEDFORWARD[ad.feedforward] if fc.law == "adaptive" else fc.law]
    P["theta0"] = theta0
    P["theta_lo"], P["theta_hi"] = ad.box(theta0, coulomb)
    P["Gamma"] = ad.gain(theta0, group, coulomb)
    P["sigma"], P["dead_zone"] = ad.sigma, ad.dead_zone
    P["dls_threshold"] = sc.safety.dls_threshold
    P["r_lo"], P["r_hi"] = reach_annulus(sc.follower, sc.safety.workspace_margin)
    wm = sc.workspace_map  # [mapping]: the follower's reference is the mapped x_v
    P["map_on"], P["map_A"], P["map_o"] = not wm.identity, wm.A, wm.o
    P["pinv_damping"] = sc.virtual.pinv_damping  # a leader with n_m > m (config_redundancy)
    P["v_ns_gain"] = sc.virtual.nullspace_gain
    if n_f > n:  # a redundant follower: the posture its null space holds
        ns = fc.nullspace
        P["posture"] = ns.posture_of(sc.follower.inverse_kinematics(np.asarray(sc.initial.x)))
        P["ns_K"], P["ns_D"] = ns.K, ns.D
    return P


def leader_params(sc: Scenario) -> np.ndarray:
    """The leader-side record of ``sc``: tracker gains and path."""
    p, n = sc.path, coordinate_count(sc.leader)
    P = new_records(leader_dtype(n))
    P["K_p"], P["K_d"] = sc.leader_control.K_p, sc.leader_control.K_d
    P["x_start"] = p.x_start
    P["unit"] = (np.asarray(p.x_end) - np.asarray(p.x_start)) / p.length
    P["length"], P["v"], P["a"] = p.length, p.cruise_speed, p.acceleration
    P["t_c"], P["t_f"] = p.t_c, p.t_f
    return P


def initial_virtual_state(P: np.ndarray, q_v: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A fresh state record: ``(q_v, z)`` given, ``theta = theta_0`` of ``P``.

    ``P`` is the follower record; the state is not started (no Euler step yet).
    """
    S = new_records(state_dtype(len(q_v), P["theta0"].shape[-1], len(z)), like=P)
    S["q_v"], S["z"] = q_v, z
    S["theta"] = P["theta0"]
    S["t_last"] = math.nan
    return S
