r"""The rigid-body regressor of a :class:`~armsync.models.chain_data.Chain`, for compiled code.

The dynamics are linear in the ten inertial parameters of each body [1]_,

.. math::
    \theta_j = (m, m c_x, m c_y, m c_z, I_{xx}, I_{xy}, I_{yy}, I_{xz}, I_{yz}, I_{zz})_j

(Pinocchio's ``Inertia.toDynamicParameters``: the first moment and the rotational inertia
about the origin of joint ``j``'s frame, in its axes). The ``register_jitable`` functions
below evaluate, without Pinocchio (so inside ``numba.njit`` code):

==============================  ================================================================
:func:`slotine_li_regressor`    ``Y (n, 10 n)``, :math:`Y \theta = M(q) a + C(q, \dot q) v + g(q)`
                                (:func:`armsync.models.pinocchio_dynamics.slotine_li_regressor`)
:func:`joint_torque_regressor`  ``R (n, 10 n)``, :math:`R \theta = M \ddot q + C(q, \dot q) \dot q
                                + g`: ``computeJointTorqueRegressor``
==============================  ================================================================

(``C`` the Christoffel Coriolis matrix of ``computeCoriolisMatrix``, ``g`` with
``model.gravity``; no armature, no friction: they are not in :math:`\theta`.)

Algorithm: a bilinear RNEA, evaluated directly rather than by polarization. The RNEA's
velocity terms are a quadratic form :math:`Q(w)` of the joint velocity; its symmetric
bilinear form :math:`\Gamma(x, y)` (:math:`\Gamma(w, w) = Q(w) = C(q, w) w`) is
:math:`C(q, x) y` for the Christoffel ``C`` (:math:`C(q, x) y = C(q, y) x`), which is what
Pinocchio's polarization :math:`\tfrac14 (Q(\dot q + v) - Q(\dot q - v))` computes in
three regressor calls. Here, in one forward pass in world coordinates (the conventions of
:mod:`armsync.models.chain`: spatial vectors linear part first, at the world origin),
with the velocities :math:`u_k = u_{\lambda(k)} + S_k x_k`, :math:`z_k = z_{\lambda(k)} +
S_k y_k` of ``x = dq`` and ``y = v``,

.. math::
    \alpha_k = \alpha_{\lambda(k)} + S_k a_k + \tfrac12\bigl((u_k \times S_k) y_k
               + (z_k \times S_k) x_k\bigr), \qquad \alpha_{-1} = (-g, 0),

and the body force, linear in the body's inertia ``Y_j`` [2]_ (Table 5.1, polarized),

.. math::
    f_j = Y_j \alpha_j + \tfrac12 \bigl(u_j \times^* Y_j z_j + z_j \times^* Y_j u_j\bigr).

Joint ``i``'s torque is :math:`\sum_{j \in \text{subtree}(i)} S_i^T f_j` [1]_; with
:math:`S_i`, :math:`\alpha_j`, :math:`u_j`, :math:`z_j` moved into joint ``j``'s frame
(:math:`m \mapsto (R_j^T (m_l + m_a \times p_j),\ R_j^T m_a)`), :math:`S_i^T f_j` is
linear in :math:`\theta_j` in closed form. With the Pinocchio inertia action
:math:`Y v = (m v_l + \omega \times h,\ I \omega + h \times v_l)` and
:math:`\beta = \alpha_l + \tfrac12 (u_a \times z_l + z_a \times u_l)`, the ten entries
of row ``i``, block ``j`` are

.. math::
    \partial_m = s_l \cdot \beta, \qquad
    \partial_h = A^T s_l + \beta \times s_a, \quad
    A = [\alpha_a]_\times + \tfrac12 (z_a u_a^T + u_a z_a^T) - (u_a \cdot z_a) I_3,

    \partial_{I_{pp}} = P_{pp}, \quad \partial_{I_{pq}} = P_{pq} + P_{qp}, \qquad
    P = s_a \alpha_a^T + \tfrac12 \bigl((s_a \times u_a) z_a^T + (s_a \times z_a) u_a^T\bigr),

(``s = S_i`` in joint ``j``'s frame; the ``h`` block because :math:`u \times (z \times e)
+ z \times (u \times e)` is :math:`(z u^T + u z^T - 2 (u \cdot z) I) e` and the angular
rows of the ``h`` columns reduce to :math:`e \times \beta`).

References
----------
.. [1] C. G. Atkeson, C. H. An, J. M. Hollerbach, "Estimation of inertial parameters of
   manipulator loads and links", Int. J. Robotics Research 5(3), 1986.
.. [2] R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer, 2008.
.. [3] J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators",
   Int. J. Robotics Research 6(3), 1987.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from armsync.models import tuple_algebra as t3
from armsync.models.base import Array
from armsync.models.chain_data import Chain

__all__ = ["joint_torque_regressor", "slotine_li_regressor"]

# -- workspace: one row of _NW floats per joint ------------------------------------------
_R = 0  # world rotation of the joint frame (9)
_P = 9  # world position of the joint frame (3)
_SL = 12  # motion subspace S, linear (3)
_SA = 15  # S, angular (3)
_UL = 18  # velocity u of x, linear (3)
_UA = 21  # u, angular (3)
_ZL = 24  # velocity z of y, linear (3)
_ZA = 27  # z, angular (3)
_AL = 30  # bilinear acceleration alpha, linear (3)
_AA = 33  # alpha, angular (3)
_NW = 36


@register_jitable
def _motion_cross(vl, va, ml, ma):  # noqa: ANN001, ANN202
    """``v x m = (omega x m_l + v_l x m_a, omega x m_a)``."""
    return t3.add(t3.cross(va, ml), t3.cross(vl, ma)), t3.cross(va, ma)


@register_jitable
def _to_local(R, p, ml, ma):  # noqa: ANN001, ANN202
    """A world motion ``(m_l, m_a)`` (at the world origin) in the frame ``(R, p)``."""
    return t3.mtv(R, t3.add(ml, t3.cross(ma, p))), t3.mtv(R, ma)


@register_jitable
def _forward(ch, q, x, y, a, w):  # noqa: ANN001, ANN202
    """Placements, ``S``, the velocities ``u`` (of ``x``), ``z`` (of ``y``) and ``alpha``."""
    nj = ch.parent.shape[0]
    zero = (0.0, 0.0, 0.0)
    for k in range(nj):
        ax = t3.vec(ch.axis, k)
        Rj = t3.mat(ch.rotation, k)
        pj = t3.vec(ch.translation, k)
        revolute = ch.kind[k] == 0
        if revolute:  # liMi = jointPlacement * M_J(q)
            Rl = t3.mm(Rj, t3.rodrigues(ax, q[k]))
            pl = pj
        else:
            Rl = Rj
            pl = t3.add(pj, t3.mv(Rj, t3.scale(ax, q[k])))
        par = ch.parent[k]
        if par < 0:
            R = Rl
            p = pl
            ul = zero
            ua = zero
            zl = zero
            za = zero
            al = t3.scale((ch.gravity[0], ch.gravity[1], ch.gravity[2]), -1.0)
            aa = zero
        else:
            Rp = t3.get9(w, par, _R)
            R = t3.mm(Rp, Rl)
            p = t3.add(t3.get3(w, par, _P), t3.mv(Rp, pl))
            ul = t3.get3(w, par, _UL)
            ua = t3.get3(w, par, _UA)
            zl = t3.get3(w, par, _ZL)
            za = t3.get3(w, par, _ZA)
            al = t3.get3(w, par, _AL)
            aa = t3.get3(w, par, _AA)
        e = t3.mv(R, ax)
        if revolute:
            sa = e
            sl = t3.cross(p, e)
        else:
            sa = zero
            sl = e
        ul = t3.axpy(x[k], sl, ul)
        ua = t3.axpy(x[k], sa, ua)
        zl = t3.axpy(y[k], sl, zl)
        za = t3.axpy(y[k], sa, za)
        dul, dua = _motion_cross(ul, ua, sl, sa)  # u x S
        dzl, dza = _motion_cross(zl, za, sl, sa)  # z x S
        hy = 0.5 * y[k]
        hx = 0.5 * x[k]
        al = t3.axpy(a[k], sl, t3.axpy(hy, dul, t3.axpy(hx, dzl, al)))
        aa = t3.axpy(a[k], sa, t3.axpy(hy, dua, t3.axpy(hx, dza, aa)))
        t3.put9(w, k, _R, R)
        t3.put3(w, k, _P, p)
        t3.put3(w, k, _SL, sl)
        t3.put3(w, k, _SA, sa)
        t3.put3(w, k, _UL, ul)
        t3.put3(w, k, _UA, ua)
        t3.put3(w, k, _ZL, zl)
        t3.put3(w, k, _ZA, za)
        t3.put3(w, k, _AL, al)
        t3.put3(w, k, _AA, aa)


@register_jitable
def _blocks(ch, w, Y):  # noqa: ANN001, ANN202
    """Row ``i``, block ``j`` of ``Y`` for every ``j`` and ``i`` = ``j`` and its ancestors."""
    nj = ch.parent.shape[0]
    for j in range(nj):
        R = t3.get9(w, j, _R)
        p = t3.get3(w, j, _P)
        ul, ua = _to_local(R, p, t3.get3(w, j, _UL), t3.get3(w, j, _UA))
        zl, za = _to_local(R, p, t3.get3(w, j, _ZL), t3.get3(w, j, _ZA))
        al, aa = _to_local(R, p, t3.get3(w, j, _AL), t3.get3(w, j, _AA))
        beta = t3.add(al, t3.scale(t3.add(t3.cross(ua, zl), t3.cross(za, ul)), 0.5))
        uz = t3.dot(ua, za)
        c = 10 * j
        i = j
        while i >= 0:
            sl, sa = _to_local(R, p, t3.get3(w, i, _SL), t3.get3(w, i, _SA))
            Y[i, c] = t3.dot(sl, beta)
            # A^T s_l = -alpha_a x s_l + (u_a (z_a . s_l) + z_a (u_a . s_l)) / 2 - (u.z) s_l
            hu = 0.5 * t3.dot(za, sl)
            hz = 0.5 * t3.dot(ua, sl)
            dh = t3.add(t3.cross(sl, aa), t3.cross(beta, sa))
            dh = t3.axpy(hu, ua, t3.axpy(hz, za, t3.axpy(-uz, sl, dh)))
            Y[i, c + 1] = dh[0]
            Y[i, c + 2] = dh[1]
            Y[i, c + 3] = dh[2]
            # P = s_a alpha_a^T + ((s_a x u_a) z_a^T + (s_a x z_a) u_a^T) / 2
            su = t3.scale(t3.cross(sa, ua), 0.5)
            sz = t3.scale(t3.cross(sa, za), 0.5)
            P00 = sa[0] * aa[0] + su[0] * za[0] + sz[0] * ua[0]
            P01 = sa[0] * aa[1] + su[0] * za[1] + sz[0] * ua[1]
            P02 = sa[0] * aa[2] + su[0] * za[2] + sz[0] * ua[2]
            P10 = sa[1] * aa[0] + su[1] * za[0] + sz[1] * ua[0]
            P11 = sa[1] * aa[1] + su[1] * za[1] + sz[1] * ua[1]
            P12 = sa[1] * aa[2] + su[1] * za[2] + sz[1] * ua[2]
            P20 = sa[2] * aa[0] + su[2] * za[0] + sz[2] * ua[0]
            P21 = sa[2] * aa[1] + su[2] * za[1] + sz[2] * ua[1]
            P22 = sa[2] * aa[2] + su[2] * za[2] + sz[2] * ua[2]
            Y[i, c + 4] = P00
            Y[i, c + 5] = P01 + P10
            Y[i, c + 6] = P11
            Y[i, c + 7] = P02 + P20
            Y[i, c + 8] = P12 + P21
            Y[i, c + 9] = P22
            i = ch.parent[i]


@register_jitable
def _regressor(ch, q, x, y, a):  # noqa: ANN001, ANN202
    """``Y (n, 10 n)``: ``Y theta = M(q) a + C(q, x) y + g(q)`` (module docstring)."""
    nj = ch.parent.shape[0]
    w = np.empty((nj, _NW))
    _forward(ch, q, x, y, a, w)
    Y = np.zeros((nj, 10 * nj))
    _blocks(ch, w, Y)
    return Y


# -- entry points (register_jitable: inlined into the caller's compiled code) ------------
@register_jitable
def slotine_li_regressor(ch: Chain, q: Array, dq: Array, v: Array, a: Array) -> Array:
    r"""Slotine–Li regressor ``Y (n, 10 n)``: :math:`Y \theta = M a + C(q, \dot q) v + g`.

    Equal to :func:`armsync.models.pinocchio_dynamics.slotine_li_regressor` (Christoffel
    ``C``, gravity once, no armature), in one bilinear RNEA pass (module docstring).
    """
    return _regressor(ch, q, dq, v, a)


@register_jitable
def joint_torque_regressor(ch: Chain, q: Array, dq: Array, ddq: Array) -> Array:
    r"""Joint torque regressor ``R (n, 10 n)``: Pinocchio's ``computeJointTorqueRegressor``.

    :math:`R \theta = M(q) \ddot q + C(q, \dot q) \dot q + g(q)`, the ``rnea`` without
    armature.
    """
    return _regressor(ch, q, dq, dq, ddq)
