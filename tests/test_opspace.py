"""Operational-space dynamics against the joint-space model they come from."""

from __future__ import annotations

import numpy as np

from armsync.models import Planar2
from armsync.models.opspace import joint_acceleration, joint_torque, opspace_terms

#: Relative tolerance of identities that hold exactly up to round-off in 2x2 inverses
#: (condition numbers up to ~1e3 away from |sin q2| < 0.1).
EXACT_RTOL = 1e-9
FD_STEP = 1e-6
FD_RTOL = 1e-6


def nonsingular_states(seed: int, count: int = 25) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        q = rng.uniform(-np.pi, np.pi, 2)
        if abs(np.sin(q[1])) > 0.2:
            out.append((q, rng.uniform(-2.0, 2.0, 2)))
    return out


def test_operational_forward_dynamics_equal_joint_space_mapped() -> None:
    rng = np.random.default_rng(10)
    for model in (Planar2(), Planar2(a1=1.2, a2=1.2), Planar2(drive="torque")):
        for q, dq in nonsingular_states(11):
            tau_q = rng.uniform(-500, 500, 2)
            ddq = joint_acceleration(model, q, dq, tau_q)
            ddx_joint = model.jacobian(q) @ ddq + model.jacobian_dot(q, dq) @ dq
            op = opspace_terms(model, q, dq)
            tau_x = np.linalg.solve(op.J.T, tau_q)
            ddx_op = np.linalg.solve(op.M_x, tau_x - op.C_x @ op.dx - op.F_x @ op.dx - op.g_x)
            assert np.allclose(ddx_op, ddx_joint, rtol=EXACT_RTOL,
                               atol=EXACT_RTOL * np.max(np.abs(ddx_joint)))
            assert np.allclose(joint_torque(op.J, tau_x), tau_q, rtol=1e-12, atol=1e-9)


def test_operational_dMx_minus_2Cx_is_skew_symmetric() -> None:
    model = Planar2(a1=1.2, a2=1.2)
    for q, dq in nonsingular_states(12):
        op = opspace_terms(model, q, dq)
        Mp = opspace_terms(model, q + FD_STEP * dq, dq).M_x
        Mm = opspace_terms(model, q - FD_STEP * dq, dq).M_x
        N = (Mp - Mm) / (2 * FD_STEP) - 2.0 * op.C_x
        assert np.max(np.abs(N + N.T)) < FD_RTOL * np.max(np.abs(op.M_x)) * np.max(np.abs(dq))


def test_operational_inertia_is_symmetric_positive_definite() -> None:
    for q, dq in nonsingular_states(13):
        op = opspace_terms(Planar2(), q, dq)
        assert np.allclose(op.M_x, op.M_x.T, rtol=1e-12, atol=1e-9)
        assert np.min(np.linalg.eigvalsh(0.5 * (op.M_x + op.M_x.T))) > 0
