"""Cost of the compiled rigid-body terms (:mod:`armsync.models.chain`) against Pinocchio.

Per arm: the median over repeats of (time of a compiled loop of 10000 calls) / 10000 for
:func:`~armsync.models.chain.all_terms` and
:func:`~armsync.models.chain.forward_dynamics_terms`, beside the median of 10000 single
timed Python calls of ``pin.computeAllTerms`` and of ``pin.crba`` + ``pin.nonLinearEffects``.

Run: ``./dev python bench/chain_terms.py`` (prints a table; nothing is asserted).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import pinocchio as pin

from armsync.config.files import load_scenario
from armsync.models.chain import all_terms, chain_of, forward_dynamics_terms
from armsync.models.pinocchio_arm import PinocchioArm

CALLS = 10000
REPEATS = 21
#: (label, scenario, side): the arms as the built-in scenarios build them (joints locked).
ARMS = (("ur10", "ur5-to-ur10", "follower"), ("panda", "ur5-to-panda", "follower"),
        ("so101", "so101-to-ur5", "leader"))


@numba.njit(nogil=True)
def loop_all_terms(ch, Q, DQ):  # noqa: ANN001, ANN201
    acc = 0.0
    for i in range(Q.shape[0]):
        H, J6, dJ6, M, C, g = all_terms(ch, Q[i], DQ[i])
        acc += H[0, 3] + J6[0, 0] + dJ6[0, 0] + M[0, 0] + C[0, 1] + g[0]
    return acc


@numba.njit(nogil=True)
def loop_forward_dynamics(ch, Q, DQ):  # noqa: ANN001, ANN201
    acc = 0.0
    for i in range(Q.shape[0]):
        M, h = forward_dynamics_terms(ch, Q[i], DQ[i])
        acc += M[0, 0] + h[0]
    return acc


def compiled_us(loop: Callable[..., float], ch: Any, Q: np.ndarray, DQ: np.ndarray) -> float:
    loop(ch, Q, DQ)  # compile, warm
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        loop(ch, Q, DQ)
        times.append((time.perf_counter() - t0) / Q.shape[0])
    return float(np.median(times)) * 1e6


def python_us(call: Callable[[np.ndarray, np.ndarray], Any], Q: np.ndarray,
              DQ: np.ndarray) -> float:
    times = np.empty(Q.shape[0])
    clock = time.perf_counter
    for i in range(Q.shape[0]):
        q, dq = Q[i], DQ[i]
        t0 = clock()
        call(q, dq)
        times[i] = clock() - t0
    return float(np.median(times)) * 1e6


def main() -> None:
    print(f"{'arm':8s} {'n':>2s} {'all_terms':>10s} {'fwd_dyn':>10s} "
          f"{'pin.computeAllTerms':>20s} {'pin.crba+nle':>13s}   [us per call]")
    for label, scenario, side in ARMS:
        arm = getattr(load_scenario(scenario), side)
        assert isinstance(arm, PinocchioArm)
        model = arm.model
        data = model.createData()
        ch = chain_of(model, model.getFrameId(arm.frame))
        rng = np.random.default_rng(0)
        Q = rng.uniform(-np.pi, np.pi, (CALLS, model.nv))
        DQ = rng.normal(0.0, 1.0, (CALLS, model.nv))
        t_all = compiled_us(loop_all_terms, ch, Q, DQ)
        t_fd = compiled_us(loop_forward_dynamics, ch, Q, DQ)

        def pin_all(q: np.ndarray, dq: np.ndarray) -> None:
            pin.computeAllTerms(model, data, q, dq)

        def pin_fd(q: np.ndarray, dq: np.ndarray) -> None:
            pin.crba(model, data, q)
            pin.nonLinearEffects(model, data, q, dq)

        t_pin = python_us(pin_all, Q, DQ)
        t_pin_fd = python_us(pin_fd, Q, DQ)
        print(f"{label:8s} {model.nv:2d} {t_all:10.3f} {t_fd:10.3f} {t_pin:20.3f} "
              f"{t_pin_fd:13.3f}")


if __name__ == "__main__":
    main()
