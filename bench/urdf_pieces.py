"""Where the time of a compiled URDF sample goes: each piece timed inside a compiled loop.

``./dev python bench/urdf_pieces.py [scenario]`` (default ur5-to-ur10) prints the median
microseconds per call of the term functions, the plant, Khatib's transform, the leader's
tracker and one controller sample, each called 20 000 times from inside numba (no Python
between calls), at the scenario's initial state with a nonzero velocity. Compiles for a
minute or two on a cold cache.
"""

from __future__ import annotations

import sys
import time

import numba
import numpy as np

import armsync
from armsync.control.params import initial_virtual_state
from armsync.engines.params import loop_args
from armsync.loop.compose import make_loop
from armsync.loop.state import initial_state, jacobian_det, split_sizes, state_sizes
from armsync.models import urdf_terms as U
from armsync.models.opspace import opspace_from_joint

N = 20_000
LOOP = make_loop(U.kinematics, U.terms, U.joint_terms, U.singularity, regressor=None,
                 plant_accel=U.accel, arrays=True)
plant_accel, leader_command, controller_step = (LOOP.plant_accel, LOOP.leader_command,
                                                LOOP.controller_step)


@numba.njit
def t_terms(c, q, dq, n):  # noqa: ANN001, ANN201
    s = 0.0
    for _ in range(n):
        s += U.terms(c, q, dq)[3][0, 0]
    return s


@numba.njit
def t_kinematics(c, q, n):  # noqa: ANN001, ANN201
    s = 0.0
    for _ in range(n):
        s += U.kinematics(c, q)[1][0, 0]
    return s


@numba.njit
def t_singularity(c, q, n):  # noqa: ANN001, ANN201
    s = 0.0
    for _ in range(n):
        s += U.singularity(c, q)
    return s


@numba.njit
def t_check(c, q, n):  # noqa: ANN001, ANN201
    s = 0.0
    for _ in range(n):
        measure, J = U.singularity_and_jacobian(c, q)
        s += measure + jacobian_det(J)
    return s


@numba.njit
def t_plant(c, q, dq, tau, n):  # noqa: ANN001, ANN201
    s = 0.0
    for _ in range(n):
        s += plant_accel(c, q, dq, tau)[0]
    return s


@numba.njit
def t_opspace(c, q, dq, n):  # noqa: ANN001, ANN201
    x, J, dJ, M, C, F, g = U.terms(c, q, dq)
    s = 0.0
    for _ in range(n):
        s += opspace_from_joint(M, C, F, g, J, dJ, 0.0)[0][0, 0]
    return s


@numba.njit
def t_leader(PL, c, q, dq, n):  # noqa: ANN001, ANN201
    s = 0.0
    for _ in range(n):
        s += leader_command(PL, 1.0, -1, c, q, dq)[0][0]
    return s


@numba.njit
def t_step(PF, S, c_m, c, q_m, q, dq, n):  # noqa: ANN001, ANN201
    D = np.empty((10, len(q)))
    for i in range(n):
        controller_step(PF, S, 1.0 + i * 1e-3, c_m, c, q_m, q, dq, dq[:len(q_m)], D)
    return D[0, 0]


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "ur5-to-ur10"
    sc = armsync.load_scenario(name)
    a = loop_args(sc)
    if not a.compiled:
        raise SystemExit(f"{name}: not on the compiled URDF path (backend {a.backend})")
    q_m, dq_m, q_v, z, q, dq = (b.copy() for b in split_sizes(initial_state(sc),
                                                               *state_sizes(sc)))
    dq[:], dq_m[:] = 0.1, 0.1
    S = initial_virtual_state(a.PF, q_v, z)
    pieces = [("follower terms (x, J, dJ, M, C, F, g)", t_terms, (a.c, q, dq)),
              ("leader kinematics (x, J)", t_kinematics, (a.c_m, q_m)),
              ("singularity measure (screened)", t_singularity, (a.c_m, q_m)),
              ("sample check (measure and det J)", t_check, (a.c_m, q_m)),
              ("plant, Eq. (1) by ABA", t_plant, (a.c_p, q, dq, np.ones(len(q)))),
              ("Khatib's transform (3)", t_opspace, (a.c, q, dq)),
              ("leader tracker", t_leader, (a.PL[0], a.c_m, q_m, dq_m)),
              ("controller sample", t_step, (a.PF[0], S[0], a.c_m, a.c, q_m, q, dq))]
    print(f"{name}: median of 5 loops of {N} calls, us per call")
    for label, fn, args in pieces:
        fn(*args, 10)  # compile
        runs = []
        for _ in range(5):
            t0 = time.perf_counter()
            fn(*args, N)
            runs.append((time.perf_counter() - t0) / N * 1e6)
        print(f"  {label:40s} {np.median(runs):7.2f}")


if __name__ == "__main__":
    main()
