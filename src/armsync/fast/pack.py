"""Packing a two-link scenario into the parameter vectors of the numba kernels."""

from __future__ import annotations

import numpy as np

from armsync.config import Scenario
from armsync.fast import planar2_kernels as K
from armsync.models.base import Array
from armsync.models.planar2 import Planar2

LAWS = {"paper": 0.0, "virtual-ff": 1.0, "oracle-ff": 2.0}


def _coeffs(arm: object) -> Array:
    if not isinstance(arm, Planar2):
        raise TypeError("the compiled kernels cover two-link (Planar2) arms only")
    return arm.coeffs


def pack_follower(sc: Scenario) -> Array:
    """``PF``: leader kinematics, follower model, virtual and follower gains, options."""
    fc = sc.follower_control
    PF = np.concatenate([_coeffs(sc.leader), _coeffs(sc.follower), sc.virtual.L1.ravel(),
                         sc.virtual.L2.ravel(), fc.K_p.ravel(), fc.K_d.ravel(),
                         fc.Lambda.ravel(),
                         [1.0 if fc.friction_model == "model" else 0.0, LAWS[fc.law]]])
    assert PF.size == K.PF_SIZE
    return PF


def pack_leader(sc: Scenario) -> Array:
    """``PL``: leader model, tracker gains, path."""
    p = sc.path
    PL = np.concatenate([_coeffs(sc.leader), sc.leader_control.K_p.ravel(),
                         sc.leader_control.K_d.ravel(), p.x_start,
                         (np.asarray(p.x_end) - np.asarray(p.x_start)) / p.length,
                         [p.length, p.cruise_speed, p.acceleration, p.t_c, p.t_f]])
    assert PL.size == K.PL_SIZE
    return PL


def pack_plant(sc: Scenario) -> Array:
    """``PC``: the follower plant's coefficients."""
    return np.array(_coeffs(sc.follower))
