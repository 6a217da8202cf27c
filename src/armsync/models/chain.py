r"""Rigid-body algorithms on a Pinocchio model's own data, for compiled (numba) code.

Pinocchio's C++ cannot be called from inside a ``numba.njit`` loop. :func:`chain_of`
copies what the algorithms need out of a ``pinocchio.Model`` (fixed base, revolute and
prismatic joints, a tree in Pinocchio's depth-first order) into a :class:`Chain`, a
named tuple of arrays; the ``register_jitable`` functions below evaluate on it what the
named Pinocchio call returns, to rounding (the tests hold them to ``1e-12`` of the
matrix norm):

==============================  =================================================================
:func:`frame_placement`         ``forwardKinematics`` + ``updateFramePlacement(...).homogeneous``
:func:`frame_jacobian`          ``computeFrameJacobian(..., LOCAL_WORLD_ALIGNED)``
:func:`frame_terms`             ``(H, J6)`` and, after ``computeJointJacobiansTimeVariation``,
                                ``getFrameJacobianTimeVariation(..., LOCAL_WORLD_ALIGNED)``
:func:`mass_matrix`             ``crba`` (symmetric, ``model.armature`` on the diagonal)
:func:`coriolis_matrix`         ``computeCoriolisMatrix``
:func:`gravity`                 ``computeGeneralizedGravity``
:func:`nonlinear_effects`       ``nonLinearEffects``
:func:`rnea`                    ``rnea`` (with ``model.armature * ddq``)
:func:`all_terms`               ``(H, J6, dJ6, M, C, g)`` of the above, in one pass
:func:`forward_dynamics_terms`  ``(M, h)``, ``h = nonLinearEffects``, in one pass
==============================  =================================================================

Conventions (Pinocchio's). Spatial vectors are 6-vectors, linear part first. Every
quantity of the passes is expressed in the world frame at the world origin, as in
Pinocchio's world-frame CRBA and Coriolis algorithms; a joint ``k`` with world placement
``(R_k, p_k)`` and unit axis ``a`` (joint frame) has the motion subspace

.. math::
    S_k = (p_k \times R_k a,\; R_k a) \ \text{(revolute)}, \qquad
    S_k = (R_k a,\; 0) \ \text{(prismatic)},

and, with ``v = (v_l, \omega)``, the motion and force cross products are
:math:`v \times m = (\omega \times m_l + v_l \times m_a,\ \omega \times m_a)` and
:math:`v \times^* f = (\omega \times f_l,\ \omega \times f_a + v_l \times f_l)`
[1]_ (Sect. 2.9). A body's inertia about the world origin is ``(m, h = m c, \bar I)``
with :math:`\bar I = R I_c R^T + m([c]_\times [c]_\times^T)`; it acts as
:math:`Y v = (m v_l + \omega \times h,\ \bar I \omega + h \times v_l)`, and composite
inertias are plain sums of these ten numbers. Because everything is in one frame, the
velocity recursion is :math:`v_k = v_{\lambda(k)} + S_k \dot q_k` and
:math:`\dot S_k = v_k \times S_k`: no spatial transforms between bodies.

Algorithms

* Forward kinematics: ``oMi[k] = oMi[parent] * jointPlacement[k] * M_J(q_k)``, with
  ``M_J`` the rotation about the axis by ``q_k`` (Rodrigues) or the translation ``a q_k``.
* RNEA, [1]_ Table 5.1, in world coordinates: :math:`a_k = a_{\lambda(k)} + S_k \ddot q_k
  + \dot S_k \dot q_k` from :math:`a_0 = (-g, 0)`, :math:`f_k = Y_k a_k + v_k \times^*
  Y_k v_k`, backward :math:`\tau_k = S_k^T f_k`, :math:`f_{\lambda(k)} \mathrel{+}= f_k`.
* CRBA, [1]_ Table 6.2, in world coordinates: composite inertias
  :math:`Y^c_k = Y_k + \sum_{\text{children}} Y^c`; :math:`F = Y^c_i S_i`,
  :math:`M_{ji} = M_{ij} = S_j^T F` for ``j`` = ``i`` and its ancestors.
* Coriolis matrix, Pinocchio's ``computeCoriolisMatrix`` (``rnea.hxx``,
  ``CoriolisMatrixForwardStep``/``BackwardStep``), the algorithm of [2]_: with the body
  tensor :math:`B_k = \tfrac12 (v_k \times^* Y_k - Y_k v_k \times + (Y_k v_k)
  \bar\times^*)` (``Inertia::variation`` plus the force-cross matrix of the momentum),
  accumulated into :math:`B^c_i` like the inertias, :math:`dF_i = Y^c_i \dot S_i + B^c_i
  S_i`; row ``i`` is :math:`C_{ij} = S_i^T dF_j` for ``j`` in the subtree of ``i``
  (``i`` included) and :math:`C_{ij} = (Y^c_i S_i)^T \dot S_j + S_i^T B^c_i S_j` for
  the ancestors ``j`` of ``i``. It is the Christoffel-symbol matrix:
  :math:`C(q, x) y = C(q, y) x`, :math:`\dot M - 2 C` is skew-symmetric and
  :math:`C \dot q + g` is the RNEA (all three are tested).
  In the world frame :math:`B = \begin{pmatrix} 0 & -[\ell]_\times \\ 0 & B_{aa}
  \end{pmatrix}` with the linear momentum :math:`\ell = m v_l + \omega \times h`, so
  each body stores ``ell`` (3) and ``B_aa`` (9):
  :math:`B_{aa} = \tfrac12 ([\omega]_\times \bar I - \bar I [\omega]_\times -
  [v_l]_\times [h]_\times - [h]_\times [v_l]_\times - [\bar I \omega + h \times
  v_l]_\times)`.
* Frame Jacobian (``LOCAL_WORLD_ALIGNED``) at the frame origin ``p_f``: column ``k``
  (``k`` moves the frame) is :math:`(S_{k,l} + S_{k,a} \times p_f,\ S_{k,a})`; its
  time variation :math:`(\dot S_{k,l} + \dot S_{k,a} \times p_f - v_p \times S_{k,a},\
  \dot S_{k,a})` with :math:`\dot S_k = v_k \times S_k` and the velocity of the frame
  origin :math:`v_p = v_{j,l} + \omega_j \times p_f` (``j`` the frame's joint), as
  ``getFrameJacobianTimeVariation`` composes it.

Allocation: each function allocates its outputs and one workspace ``(nj, _NW)`` that
holds every per-joint quantity; the spatial algebra works on tuples of floats (kept in
registers by LLVM).

References
----------
.. [1] R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer, 2008: Table 5.1
   (RNEA), Table 6.2 (CRBA).
.. [2] S. Echeandia and P. M. Wensing, "Numerical methods to compute the Coriolis matrix
   and Christoffel symbols for rigid-body systems", J. Comput. Nonlinear Dynam. 16(9),
   2021.
.. [3] J. Carpentier et al., "The Pinocchio C++ library", IEEE/SICE SII, 2019.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from armsync.models import tuple_algebra as t3
from armsync.models.base import Array
from armsync.models.chain_data import PRISMATIC_JOINTS, REVOLUTE_JOINTS, Chain, chain_of

__all__ = ["REVOLUTE_JOINTS", "PRISMATIC_JOINTS", "Chain", "all_terms", "chain_of",
           "coriolis_matrix", "forward_dynamics_terms", "frame_jacobian", "frame_placement",
           "frame_terms", "gravity", "mass_matrix", "nonlinear_effects", "rnea"]


_R = 0  # world rotation of the joint frame (9)
_P = 9  # world position of the joint frame (3)
_SL = 12  # motion subspace S, linear (3)
_SA = 15  # motion subspace S, angular (3)
_VL = 18  # spatial velocity v, linear (3)
_VA = 21  # spatial velocity v, angular (3)
_DL = 24  # dS = v x S, linear (3)
_DA = 27  # dS, angular (3)
_M = 30  # mass (body, then composite) (1)
_H = 31  # first moment m c about the world origin (3)
_IB = 34  # rotational inertia about the world origin (9)
_EL = 43  # B tensor: linear momentum ell (3)
_BA = 46  # B tensor: angular-angular block (9)
_FL = 55  # RNEA force f, linear (3)
_FA = 58  # RNEA force f, angular (3)
_XL = 61  # Coriolis: dF = Yc dS + Bc S, linear (3)
_XA = 64  # dF, angular (3)
_NW = 67


@register_jitable
def _forward(ch, q, dq, ddq, w, velocity, inertia, coriolis, forces, acceleration):  # noqa: ANN001, ANN202
    """Forward pass over the joints: placements and ``S`` always, then on request.

    ``velocity``: ``v``, ``dS``; ``inertia``: body world inertias; ``coriolis``: body ``B``
    (needs both); ``forces``: RNEA body forces ``f = Y a + v x* Y v`` (needs both), with
    ``ddq`` when ``acceleration`` (else ``ddq = 0``).
    """
    nj = ch.parent.shape[0]
    g = (ch.gravity[0], ch.gravity[1], ch.gravity[2])
    zero = (0.0, 0.0, 0.0)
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
        else:
            Rp = t3.get9(w, par, _R)
            R = t3.mm(Rp, Rl)
            p = t3.add(t3.get3(w, par, _P), t3.mv(Rp, pl))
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
        vl = zero
        va = zero
        dl = zero
        da = zero
        if velocity:
            if par < 0:
                vl = t3.scale(sl, dq[k])
                va = t3.scale(sa, dq[k])
            else:
                vl = t3.axpy(dq[k], sl, t3.get3(w, par, _VL))
                va = t3.axpy(dq[k], sa, t3.get3(w, par, _VA))
            t3.put3(w, k, _VL, vl)
            t3.put3(w, k, _VA, va)
            dl = t3.add(t3.cross(va, sl), t3.cross(vl, sa))  # dS = v x S
            da = t3.cross(va, sa)
            t3.put3(w, k, _DL, dl)
            t3.put3(w, k, _DA, da)
        if inertia:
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
            w[k, _M] = m
            t3.put3(w, k, _H, h)
            t3.put9(w, k, _IB, Ib)
            if coriolis:
                ell, fa = t3.inertia_times(m, h, Ib, vl, va)
                W = (0.0, -va[2], va[1], va[2], 0.0, -va[0], -va[1], va[0], 0.0)
                WI = t3.mm(W, Ib)
                IW = t3.mm(Ib, W)
                d = t3.dot(vl, h)
                hv = (h[0] * vl[0], h[0] * vl[1], h[0] * vl[2], h[1] * vl[0], h[1] * vl[1],
                      h[1] * vl[2], h[2] * vl[0], h[2] * vl[1], h[2] * vl[2])
                # 0.5 (W Ib - Ib W - (h vl^T + vl h^T - 2 (vl.h) I) - [fa]x)
                Baa = (0.5 * (WI[0] - IW[0]) - hv[0] + d,
                       0.5 * (WI[1] - IW[1] - hv[1] - hv[3] + fa[2]),
                       0.5 * (WI[2] - IW[2] - hv[2] - hv[6] - fa[1]),
                       0.5 * (WI[3] - IW[3] - hv[3] - hv[1] - fa[2]),
                       0.5 * (WI[4] - IW[4]) - hv[4] + d,
                       0.5 * (WI[5] - IW[5] - hv[5] - hv[7] + fa[0]),
                       0.5 * (WI[6] - IW[6] - hv[6] - hv[2] + fa[1]),
                       0.5 * (WI[7] - IW[7] - hv[7] - hv[5] - fa[0]),
                       0.5 * (WI[8] - IW[8]) - hv[8] + d)
                t3.put3(w, k, _EL, ell)
                t3.put9(w, k, _BA, Baa)
            if forces:  # RNEA, Featherstone Table 5.1, in world coordinates
                if par < 0:
                    al = t3.scale(g, -1.0)
                    aa = zero
                else:
                    al = t3.get3(w, par, _XL)  # the parent's acceleration (slot reused)
                    aa = t3.get3(w, par, _XA)
                al = t3.axpy(dq[k], dl, al)
                aa = t3.axpy(dq[k], da, aa)
                if acceleration:
                    al = t3.axpy(ddq[k], sl, al)
                    aa = t3.axpy(ddq[k], sa, aa)
                t3.put3(w, k, _XL, al)
                t3.put3(w, k, _XA, aa)
                fl, fa = t3.inertia_times(m, h, Ib, al, aa)
                hl, ha = t3.inertia_times(m, h, Ib, vl, va)
                fl = t3.add(fl, t3.cross(va, hl))  # v x* (Y v)
                fa = t3.add(t3.add(fa, t3.cross(va, ha)), t3.cross(vl, hl))
                t3.put3(w, k, _FL, fl)
                t3.put3(w, k, _FA, fa)


@register_jitable
def _frame_pose(ch, w):  # noqa: ANN001, ANN202
    """World ``(R_f, p_f)`` of the frame: ``oMi[joint] * placement``."""
    Rf = t3.mat2(ch.frame_rotation)
    pf = (ch.frame_translation[0], ch.frame_translation[1], ch.frame_translation[2])
    j = ch.frame_joint[0]
    if j < 0:
        return Rf, pf
    Rj = t3.get9(w, j, _R)
    return t3.mm(Rj, Rf), t3.add(t3.get3(w, j, _P), t3.mv(Rj, pf))


@register_jitable
def _homogeneous(Rf, pf):  # noqa: ANN001, ANN202
    """The 4x4 homogeneous matrix of ``(R, p)``."""
    H = np.zeros((4, 4))
    for r in range(3):
        H[r, 0] = Rf[3 * r]
        H[r, 1] = Rf[3 * r + 1]
        H[r, 2] = Rf[3 * r + 2]
        H[r, 3] = pf[r]
    H[3, 3] = 1.0
    return H


@register_jitable
def _jacobians(ch, w, pf, J, dJ, with_dot):  # noqa: ANN001, ANN202
    """Frame Jacobian and its time variation (``LOCAL_WORLD_ALIGNED``) into ``J``, ``dJ``."""
    nj = ch.parent.shape[0]
    j = ch.frame_joint[0]
    if with_dot and j >= 0:  # velocity of the frame origin
        vp = t3.add(t3.get3(w, j, _VL), t3.cross(t3.get3(w, j, _VA), pf))
    else:
        vp = (0.0, 0.0, 0.0)
    for k in range(nj):
        if ch.support[k] == 0:
            continue
        sa = t3.get3(w, k, _SA)
        lin = t3.add(t3.get3(w, k, _SL), t3.cross(sa, pf))
        for r in range(3):
            J[r, k] = lin[r]
            J[r + 3, k] = sa[r]
        if with_dot:
            da = t3.get3(w, k, _DA)
            dlin = t3.sub(t3.add(t3.get3(w, k, _DL), t3.cross(da, pf)), t3.cross(vp, sa))
            for r in range(3):
                dJ[r, k] = dlin[r]
                dJ[r + 3, k] = da[r]


@register_jitable
def _backward(ch, w, M, C, g, tau, coriolis, gravity, forces):  # noqa: ANN001, ANN202
    """Backward pass: CRBA into ``M``, and on request Coriolis ``C``, gravity ``g``, RNEA ``tau``.

    Composite inertias (and ``B``, forces) are accumulated into the parent's slots.
    """
    nj = ch.parent.shape[0]
    gv = (ch.gravity[0], ch.gravity[1], ch.gravity[2])
    for i in range(nj - 1, -1, -1):
        m = w[i, _M]
        h = t3.get3(w, i, _H)
        Ib = t3.get9(w, i, _IB)
        sl = t3.get3(w, i, _SL)
        sa = t3.get3(w, i, _SA)
        agl, aga = t3.inertia_times(m, h, Ib, sl, sa)  # Ag = Yc S
        M[i, i] = t3.dot(sl, agl) + t3.dot(sa, aga) + ch.armature[i]
        if coriolis:
            ell = t3.get3(w, i, _EL)
            Baa = t3.get9(w, i, _BA)
            dsl = t3.get3(w, i, _DL)
            dsa = t3.get3(w, i, _DA)
            xl, xa = t3.inertia_times(m, h, Ib, dsl, dsa)  # dF = Yc dS + Bc S
            xl = t3.add(xl, t3.cross(sa, ell))
            xa = t3.add(xa, t3.mv(Baa, sa))
            t3.put3(w, i, _XL, xl)
            t3.put3(w, i, _XA, xa)
            for j in range(i, ch.subtree_end[i]):
                C[i, j] = t3.dot(sl, t3.get3(w, j, _XL)) + t3.dot(sa, t3.get3(w, j, _XA))
            rb = t3.add(t3.cross(ell, sl), t3.mtv(Baa, sa))  # angular part of S^T Bc
        j = ch.parent[i]
        while j >= 0:
            slj = t3.get3(w, j, _SL)
            saj = t3.get3(w, j, _SA)
            M[i, j] = t3.dot(slj, agl) + t3.dot(saj, aga)
            M[j, i] = M[i, j]
            if coriolis:
                C[i, j] = (t3.dot(agl, t3.get3(w, j, _DL)) + t3.dot(aga, t3.get3(w, j, _DA))
                           + t3.dot(rb, saj))
            j = ch.parent[j]
        if gravity:  # S^T Yc (-g, 0)
            g[i] = -(m * t3.dot(sl, gv) + t3.dot(sa, t3.cross(h, gv)))
        if forces:
            fl = t3.get3(w, i, _FL)
            fa = t3.get3(w, i, _FA)
            tau[i] = t3.dot(sl, fl) + t3.dot(sa, fa)
        par = ch.parent[i]
        if par >= 0:
            w[par, _M] += m
            for r in range(3):
                w[par, _H + r] += h[r]
            for r in range(9):
                w[par, _IB + r] += Ib[r]
            if coriolis:
                for r in range(3):
                    w[par, _EL + r] += w[i, _EL + r]
                for r in range(9):
                    w[par, _BA + r] += w[i, _BA + r]
            if forces:
                for r in range(3):
                    w[par, _FL + r] += w[i, _FL + r]
                    w[par, _FA + r] += w[i, _FA + r]


@register_jitable
def _rnea_backward(ch, w, tau):  # noqa: ANN001, ANN202
    """RNEA backward pass alone: ``tau_i = S_i^T f_i``, ``f_parent += f_i``."""
    nj = ch.parent.shape[0]
    for i in range(nj - 1, -1, -1):
        tau[i] = t3.dot(t3.get3(w, i, _SL), t3.get3(w, i, _FL)) + t3.dot(t3.get3(w, i, _SA),
                                                                 t3.get3(w, i, _FA))
        par = ch.parent[i]
        if par >= 0:
            for r in range(3):
                w[par, _FL + r] += w[i, _FL + r]
                w[par, _FA + r] += w[i, _FA + r]


# -- entry points (register_jitable: inlined into the caller's compiled code) ------------
@register_jitable
def frame_placement(ch: Chain, q: Array) -> Array:
    """Frame placement ``H`` (4, 4): ``forwardKinematics`` + ``updateFramePlacement``."""
    w = np.empty((ch.parent.shape[0], _NW))
    _forward(ch, q, q, q, w, False, False, False, False, False)
    Rf, pf = _frame_pose(ch, w)
    return _homogeneous(Rf, pf)


@register_jitable
def frame_jacobian(ch: Chain, q: Array) -> tuple[Array, Array]:
    """``(H, J6)``: ``computeFrameJacobian(..., LOCAL_WORLD_ALIGNED)``, linear rows first."""
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, q, q, w, False, False, False, False, False)
    Rf, pf = _frame_pose(ch, w)
    J = np.zeros((6, nj))
    _jacobians(ch, w, pf, J, J, False)
    return _homogeneous(Rf, pf), J


@register_jitable
def frame_terms(ch: Chain, q: Array, dq: Array) -> tuple[Array, Array, Array]:
    """``(H, J6, dJ6)``, ``dJ6`` of ``getFrameJacobianTimeVariation(..., LOCAL_WORLD_ALIGNED)``."""
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, dq, q, w, True, False, False, False, False)
    Rf, pf = _frame_pose(ch, w)
    J = np.zeros((6, nj))
    dJ = np.zeros((6, nj))
    _jacobians(ch, w, pf, J, dJ, True)
    return _homogeneous(Rf, pf), J, dJ


@register_jitable
def mass_matrix(ch: Chain, q: Array) -> Array:
    """Joint-space inertia ``M`` (n, n), symmetric: ``crba`` (CRBA, Featherstone Table 6.2)."""
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, q, q, w, False, True, False, False, False)
    M = np.zeros((nj, nj))
    _backward(ch, w, M, M, q, q, False, False, False)
    return M


@register_jitable
def coriolis_matrix(ch: Chain, q: Array, dq: Array) -> Array:
    """Coriolis matrix ``C`` (n, n): ``computeCoriolisMatrix`` (Echeandia & Wensing 2021)."""
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, dq, q, w, True, True, True, False, False)
    M = np.zeros((nj, nj))
    C = np.zeros((nj, nj))
    _backward(ch, w, M, C, q, q, True, False, False)
    return C


@register_jitable
def gravity(ch: Chain, q: Array) -> Array:
    """Generalized gravity ``g`` (n,): ``computeGeneralizedGravity``."""
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, q, q, w, False, True, False, False, False)
    M = np.empty((nj, nj))
    g = np.empty(nj)
    _backward(ch, w, M, M, g, g, False, True, False)
    return g


@register_jitable
def nonlinear_effects(ch: Chain, q: Array, dq: Array) -> Array:
    """``C(q, dq) dq + g(q)`` (n,): ``nonLinearEffects`` (RNEA with ``ddq = 0``)."""
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, dq, dq, w, True, True, False, True, False)
    h = np.empty(nj)
    _rnea_backward(ch, w, h)
    return h


@register_jitable
def rnea(ch: Chain, q: Array, dq: Array, ddq: Array) -> Array:
    """Inverse dynamics ``M ddq + C dq + g`` (n,): ``rnea`` (Featherstone Table 5.1)."""
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, dq, ddq, w, True, True, False, True, True)
    tau = np.empty(nj)
    _rnea_backward(ch, w, tau)
    for i in range(nj):
        tau[i] += ch.armature[i] * ddq[i]
    return tau


@register_jitable
def all_terms(ch: Chain, q: Array, dq: Array) -> tuple[Array, Array, Array, Array, Array,
                                                        Array]:
    """``(H, J6, dJ6, M, C, g)`` in one forward and one backward pass.

    Each equals :func:`frame_terms`, :func:`mass_matrix`, :func:`coriolis_matrix` and
    :func:`gravity`; the placements, ``S``, ``v`` and ``dS`` are computed once.
    """
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, dq, q, w, True, True, True, False, False)
    Rf, pf = _frame_pose(ch, w)
    J = np.zeros((6, nj))
    dJ = np.zeros((6, nj))
    _jacobians(ch, w, pf, J, dJ, True)
    M = np.zeros((nj, nj))
    C = np.zeros((nj, nj))
    g = np.empty(nj)
    _backward(ch, w, M, C, g, g, True, True, False)
    return _homogeneous(Rf, pf), J, dJ, M, C, g


@register_jitable
def forward_dynamics_terms(ch: Chain, q: Array, dq: Array) -> tuple[Array, Array]:
    """``(M, h)``: ``crba`` and ``nonLinearEffects`` (CRBA + RNEA sharing one forward pass).

    The plant's ``M ddq = tau - h - ...``.
    """
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, dq, dq, w, True, True, False, True, False)
    M = np.zeros((nj, nj))
    h = np.empty(nj)
    _backward(ch, w, M, M, h, h, False, False, True)
    return M, h
