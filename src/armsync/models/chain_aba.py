r"""Forward dynamics by the articulated-body algorithm, for compiled (numba) code: :func:`aba`.

:func:`aba` evaluates on a :class:`~armsync.models.chain_data.Chain` what
``pinocchio.aba(model, data, q, dq, tau)`` returns: the joint accelerations

.. math::
    \ddot q = M(q)^{-1} (\tau - h(q, \dot q)), \qquad
    M = \text{crba (with model.armature on the diagonal)}, \quad h = \text{nonLinearEffects},

the plant's Eq. (1) without friction, in :math:`O(n)` and without forming or factoring
``M``. It is Featherstone's articulated-body algorithm [1]_ (Table 7.1) written, as
Pinocchio's ``abaWorldConvention`` (``aba.hxx``) writes it, with every spatial quantity
in the world frame at the world origin (the conventions of :mod:`armsync.models.chain`:
6-vectors linear part first, :math:`S_k = (p_k \times R_k a, R_k a)` revolute,
:math:`(R_k a, 0)` prismatic). In one frame no spatial transform is needed between a
body and its parent: articulated inertias and bias forces are added as they are.

Passes, for joints ``i`` in depth-first order (parent ``\lambda(i) < i``):

1. forward: placement, :math:`S_i`, :math:`v_i = v_{\lambda(i)} + S_i \dot q_i`, the
   velocity-product acceleration :math:`c_i = v_{\lambda(i)} \times S_i \dot q_i`
   (``jdata.c() = 0`` for these joints), the body's world inertia :math:`I^A_i = Y_i`
   and bias force :math:`p^A_i = v_i \times^* Y_i v_i`;
2. backward (``i = n-1 .. 0``): :math:`U_i = I^A_i S_i`,
   :math:`D_i = S_i^T U_i + \text{armature}_i` (Pinocchio adds ``model.armature`` to
   ``StU`` before inverting it: the rotor inertia of the joint),
   :math:`u_i = \tau_i - S_i^T p^A_i`; for a non-root joint
   :math:`I^a = I^A_i - U_i U_i^T / D_i`, :math:`p^a = p^A_i + I^a c_i + U_i u_i / D_i`,
   :math:`I^A_{\lambda(i)} \mathrel{+}= I^a`, :math:`p^A_{\lambda(i)} \mathrel{+}= p^a`;
3. forward: :math:`a' = a_{\lambda(i)} + c_i` from :math:`a_{-1} = (-g, 0)` (gravity as
   a base acceleration, ``model.gravity``), :math:`\ddot q_i = (u_i - U_i^T a') / D_i`,
   :math:`a_i = a' + S_i \ddot q_i`.

A world-frame articulated inertia is a symmetric 6x6 matrix
:math:`\begin{pmatrix} A & B \\ B^T & C \end{pmatrix}`, stored as the three row-major
3x3 blocks (a body's is :math:`A = m 1`, :math:`B = -[h]_\times`, :math:`C = \bar I`,
with :math:`h = m c` and :math:`\bar I` about the world origin, as in
:mod:`armsync.models.chain`).

Allocation: one workspace ``(nj, _NW)`` and the output; everything else is tuples of
floats (registers). The passes are one function body: no call takes the ``Chain``.

References
----------
.. [1] R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer, 2008: Table 7.1
   (articulated-body algorithm).
.. [2] J. Carpentier et al., "The Pinocchio C++ library", IEEE/SICE SII, 2019
   (``include/pinocchio/algorithm/aba.hxx``, ``AbaWorldConvention*Step``).
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from armsync.models import tuple_algebra as t3
from armsync.models.base import Array
from armsync.models.chain_data import Chain

__all__ = ["aba"]

# -- workspace: one row of _NW floats per joint ------------------------------------------
_R = 0  # world rotation of the joint frame (9); pass 1 only
_P = 9  # world position of the joint frame (3); pass 1 only
_VL = 12  # spatial velocity v, linear (3); pass 1 only
_VA = 15  # v, angular (3)
_SL = 18  # motion subspace S, linear (3)
_SA = 21  # S, angular (3)
_CL = 24  # bias acceleration c (3); in pass 3 the acceleration a_i
_CA = 27  # c, angular (3)
_IAA = 30  # articulated inertia, block A (linear-linear) (9)
_IAB = 39  # block B (linear-angular) (9)
_IAC = 48  # block C (angular-angular) (9)
_PL = 57  # articulated bias force p^A, linear (3)
_PA = 60  # p^A, angular (3)
_UL = 63  # U = I^A S, linear (3)
_UA = 66  # U, angular (3)
_DINV = 69  # 1 / D (1)
_U = 70  # u = tau - S^T p^A (1)
_NW = 71


@register_jitable
def _outer(a, b, s):  # noqa: ANN001, ANN202
    """``s a b^T`` as a row-major 9-tuple."""
    return (s * a[0] * b[0], s * a[0] * b[1], s * a[0] * b[2],
            s * a[1] * b[0], s * a[1] * b[1], s * a[1] * b[2],
            s * a[2] * b[0], s * a[2] * b[1], s * a[2] * b[2])


@register_jitable
def _sub9(A, B):  # noqa: ANN001, ANN202
    """``A - B`` of two 9-tuples."""
    return (A[0] - B[0], A[1] - B[1], A[2] - B[2], A[3] - B[3], A[4] - B[4], A[5] - B[5],
            A[6] - B[6], A[7] - B[7], A[8] - B[8])


@register_jitable
def _times(A, B, C, xl, xa):  # noqa: ANN001, ANN202
    """``I x`` for the 6x6 ``I = [[A, B], [B^T, C]]``: ``(A x_l + B x_a, B^T x_l + C x_a)``."""
    return t3.add(t3.mv(A, xl), t3.mv(B, xa)), t3.add(t3.mtv(B, xl), t3.mv(C, xa))


@register_jitable
def aba(ch: Chain, q: Array, dq: Array, tau: Array) -> Array:
    r"""Joint accelerations ``ddq`` (n,): ``pinocchio.aba`` (Featherstone Table 7.1).

    ``ddq = M^{-1} (tau - h)`` with ``M`` the ``crba`` (``model.armature`` included) and
    ``h`` the ``nonLinearEffects`` (``model.gravity`` included). A new array.
    """
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    ddq = np.empty(nj)
    zero = (0.0, 0.0, 0.0)
    # pass 1: kinematics, body inertias and bias forces
    for k in range(nj):
        a = t3.vec(ch.axis, k)
        Rj = t3.mat(ch.rotation, k)
        pj = t3.vec(ch.translation, k)
        revolute = ch.kind[k] == 0
        if revolute:  # liMi = jointPlacement * M_J(q)
            Rl = t3.mm(Rj, t3.rodrigues(a, q[k]))
            pl = pj
        else:
            Rl = Rj
            pl = t3.add(pj, t3.mv(Rj, t3.scale(a, q[k])))
        par = ch.parent[k]
        if par < 0:
            R = Rl
            p = pl
            vpl = zero
            vpa = zero
        else:
            Rp = t3.get9(w, par, _R)
            R = t3.mm(Rp, Rl)
            p = t3.add(t3.get3(w, par, _P), t3.mv(Rp, pl))
            vpl = t3.get3(w, par, _VL)
            vpa = t3.get3(w, par, _VA)
        t3.put9(w, k, _R, R)
        t3.put3(w, k, _P, p)
        ax = t3.mv(R, a)
        if revolute:
            sa = ax
            sl = t3.cross(p, ax)
        else:
            sa = zero
            sl = ax
        t3.put3(w, k, _SL, sl)
        t3.put3(w, k, _SA, sa)
        jl = t3.scale(sl, dq[k])  # joint velocity S dq
        ja = t3.scale(sa, dq[k])
        vl = t3.add(vpl, jl)
        va = t3.add(vpa, ja)
        t3.put3(w, k, _VL, vl)
        t3.put3(w, k, _VA, va)
        # c = v_parent x (S dq)
        t3.put3(w, k, _CL, t3.add(t3.cross(vpa, jl), t3.cross(vpl, ja)))
        t3.put3(w, k, _CA, t3.cross(vpa, ja))
        # body inertia about the world origin: (m, h = m c, Ib)
        m = ch.mass[k]
        c = t3.add(p, t3.mv(R, t3.vec(ch.com, k)))
        h = t3.scale(c, m)
        Ic = t3.mmt(t3.mm(R, t3.mat(ch.inertia, k)), R)
        cc = t3.dot(c, c)
        Ib = (Ic[0] + m * (cc - c[0] * c[0]), Ic[1] - m * c[0] * c[1],
              Ic[2] - m * c[0] * c[2],
              Ic[3] - m * c[1] * c[0], Ic[4] + m * (cc - c[1] * c[1]),
              Ic[5] - m * c[1] * c[2],
              Ic[6] - m * c[2] * c[0], Ic[7] - m * c[2] * c[1],
              Ic[8] + m * (cc - c[2] * c[2]))
        t3.put9(w, k, _IAA, (m, 0.0, 0.0, 0.0, m, 0.0, 0.0, 0.0, m))
        t3.put9(w, k, _IAB, (0.0, h[2], -h[1], -h[2], 0.0, h[0], h[1], -h[0], 0.0))  # -[h]x
        t3.put9(w, k, _IAC, Ib)
        hl, ha = t3.inertia_times(m, h, Ib, vl, va)  # momentum Y v
        t3.put3(w, k, _PL, t3.cross(va, hl))  # p^A = v x* (Y v)
        t3.put3(w, k, _PA, t3.add(t3.cross(va, ha), t3.cross(vl, hl)))
    # pass 2: articulated inertias and bias forces, children into parents
    for i in range(nj - 1, -1, -1):
        sl = t3.get3(w, i, _SL)
        sa = t3.get3(w, i, _SA)
        A = t3.get9(w, i, _IAA)
        B = t3.get9(w, i, _IAB)
        C = t3.get9(w, i, _IAC)
        fl = t3.get3(w, i, _PL)
        fa = t3.get3(w, i, _PA)
        ul, ua = _times(A, B, C, sl, sa)  # U = I^A S
        dinv = 1.0 / (t3.dot(sl, ul) + t3.dot(sa, ua) + ch.armature[i])
        u = tau[i] - t3.dot(sl, fl) - t3.dot(sa, fa)
        t3.put3(w, i, _UL, ul)
        t3.put3(w, i, _UA, ua)
        w[i, _DINV] = dinv
        w[i, _U] = u
        par = ch.parent[i]
        if par >= 0:
            A = _sub9(A, _outer(ul, ul, dinv))  # I^a = I^A - U D^-1 U^T
            B = _sub9(B, _outer(ul, ua, dinv))
            C = _sub9(C, _outer(ua, ua, dinv))
            xl, xa = _times(A, B, C, t3.get3(w, i, _CL), t3.get3(w, i, _CA))
            s = dinv * u
            fl = t3.add(t3.add(fl, xl), t3.scale(ul, s))  # p^a = p^A + I^a c + U D^-1 u
            fa = t3.add(t3.add(fa, xa), t3.scale(ua, s))
            for r in range(9):
                w[par, _IAA + r] += A[r]
                w[par, _IAB + r] += B[r]
                w[par, _IAC + r] += C[r]
            for r in range(3):
                w[par, _PL + r] += fl[r]
                w[par, _PA + r] += fa[r]
    # pass 3: accelerations, gravity as the base's acceleration (-g, 0)
    g0 = (-ch.gravity[0], -ch.gravity[1], -ch.gravity[2])
    for k in range(nj):
        par = ch.parent[k]
        if par < 0:
            al = t3.add(g0, t3.get3(w, k, _CL))
            aa = t3.get3(w, k, _CA)
        else:
            al = t3.add(t3.get3(w, par, _CL), t3.get3(w, k, _CL))
            aa = t3.add(t3.get3(w, par, _CA), t3.get3(w, k, _CA))
        ul = t3.get3(w, k, _UL)
        ua = t3.get3(w, k, _UA)
        dd = w[k, _DINV] * (w[k, _U] - t3.dot(ul, al) - t3.dot(ua, aa))
        ddq[k] = dd
        t3.put3(w, k, _CL, t3.axpy(dd, t3.get3(w, k, _SL), al))
        t3.put3(w, k, _CA, t3.axpy(dd, t3.get3(w, k, _SA), aa))
    return ddq
