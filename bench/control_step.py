"""Time one control step (virtual manipulator + follower law) for each built-in arm pair.

Run: ``./dev python bench/control_step.py`` — prints a table; nothing is asserted.
The step is what a 1 kHz loop would run per sample: Eq. (8), (10), (11), (19) for the
virtual manipulator and (21)-(28) for the follower, from measured ``q_m``, ``q``, ``dq``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import armsync
from armsync.control.follower import follower_torque
from armsync.control.virtual import virtual_manipulator
from armsync.simulator import initial_state, split_state

REPEATS = 2000
WARMUP = 200


def time_step(name: str) -> tuple[int, float, float]:
    sc = armsync.load_scenario(name)
    y = initial_state(sc)
    q_m, _, q_v, z, q, dq = split_state(y, sc.leader.n)
    dq = dq + 0.01

    def step() -> np.ndarray:
        x_m = sc.leader.fk(q_m)
        vm = virtual_manipulator(sc.leader, sc.virtual, q_v, z, x_m)
        return follower_torque(sc.follower, sc.follower_control, sc.virtual, q, dq,
                               vm.x_v, vm.dx_v, vm.e_v, z).tau

    for _ in range(WARMUP):
        step()
    samples = []
    for _ in range(REPEATS):
        t0 = time.perf_counter_ns()
        step()
        samples.append((time.perf_counter_ns() - t0) / 1e3)
    samples.sort()
    return sc.leader.n, statistics.median(samples), samples[int(0.99 * len(samples)) - 1]


def main() -> None:
    print(f"{'scenario':22s} {'n':>2s} {'median [us]':>12s} {'p99 [us]':>10s}")
    for name in ("paper", "ur5-to-ur10", "z1-to-ur5"):
        n, med, p99 = time_step(name)
        print(f"{name:22s} {n:2d} {med:12.1f} {p99:10.1f}")


if __name__ == "__main__":
    main()
