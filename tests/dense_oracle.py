"""Test oracle: the fish's equations of motion as a dense (3+N) x (3+N) mass matrix and an
unrolled Cholesky solve, O(N^3) -- the library's right-hand side before the O(N) recursion.

``M(q) q'' = Q(t, q, q')``: ``M`` assembled from the mass elements (body Kirchhoff mass,
each segment's normal motion carrying ``m_w + mu`` per length integrated exactly by 2 Gauss
points, tangential motion ``mu``), ``Q`` from the shared velocity-dependent wrenches
(``model.velocity_terms``) mapped through the Jacobians. Same signature and outputs as
``fishjax.physics.articulated.dynamics`` (the O(N) articulated-body recursion it checks).
"""
from __future__ import annotations

import numpy as np

from fishjax.physics.model import (
    Fish,
    _barrier,
    diagnostics,
    velocity_terms,
)

_GAUSS = (0.5 - 0.5 / 3**0.5, 0.5 + 0.5 / 3**0.5)  # 2-point Gauss nodes on [0, 1]


def cholesky_solve(M, rhs, xp=np):
    """Solve ``M x = b`` for each b in ``rhs``. M is an n x n nested list of arrays (SPD),
    each b a list of n arrays; unrolled over the static n, elementwise over the batch."""
    n = len(M)
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        acc = M[j][j]
        for k in range(j):
            acc = acc - L[j][k] * L[j][k]
        L[j][j] = acc**0.5
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            acc = M[i][j]
            for k in range(j):
                acc = acc - L[i][k] * L[j][k]
            L[i][j] = acc * inv
        L = _barrier(xp, L)
    out = []
    for b in rhs:
        z = [None] * n
        for i in range(n):
            acc = b[i]
            for k in range(i):
                acc = acc - L[i][k] * z[k]
            z[i] = acc / L[i][i]
        x = [None] * n
        for i in reversed(range(n)):
            acc = z[i]
            for k in range(i + 1, n):
                acc = acc - L[k][i] * x[k]
            x[i] = acc / L[i][i]
        out.append(x)
    return out


def dense_dynamics(fish: Fish, q, qd, command, xp=np, anchored: bool = False):
    """``(qdd, aux)`` exactly as ``articulated.dynamics``, by the dense mass matrix."""
    T = velocity_terms(fish, q, qd, xp)
    N, L, m_w, mu = T.N, T.L, T.m_w, T.mu
    n = 3 + N
    phi, dphi, psi = T.phi, T.dphi, T.psi
    nx, ny, tx, ty, px, py, rx, ry = T.nx, T.ny, T.tx, T.ty, T.px, T.py, T.rx, T.ry
    Fx, Fy, Fm = T.Fx, T.Fy, T.Fm

    # Jacobian row of u_i . p_i (u = n_i or t_i): dq = (x, y, psi, phi_0..phi_{N-1});
    # phi_k rotates everything beyond p_k, so d p_i / d phi_k = rot90(p_i - p_k) for k < i.
    def row(ux, uy, i):
        out = [ux, uy, uy * rx[i] - ux * ry[i]]
        out += [uy * (px[i] - px[k]) - ux * (py[i] - py[k]) for k in range(i)]
        return out + [None] * (N - i)  # None: structural zero

    # --- mass matrix: sum over mass elements c_e h_e h_e^T. Normal motion of a segment
    # carries m_w + mu per length (integrated exactly by 2 Gauss points: the integrand is
    # quadratic in arc length s, which adds s to the psi and phi_k<=i entries), tangential
    # motion mu (independent of s).
    M = [[0.0] * n for _ in range(n)]

    def add(coef, h):
        for p_, hp in enumerate(h):
            if hp is None:
                continue
            chp = coef * hp
            for q_ in range(p_, n):
                if h[q_] is not None:
                    M[p_][q_] = M[p_][q_] + chp * h[q_]

    rows_n, rows_t = _barrier(xp, ([row(nx[i], ny[i], i) for i in range(N)], [row(tx[i], ty[i], i) for i in range(N)]))
    for i in range(N):
        h_n = rows_n[i]
        for g in _GAUSS:
            s_ = g * L[i]
            h = h_n[:2] + [h_n[2] + s_] + [(h_n[3 + k] if k < i else 0.0) + s_ for k in range(i + 1)] + [None] * (N - i - 1)
            add(0.5 * (m_w[i] + mu[i]) * L[i], h)
        add(mu[i] * L[i], rows_t[i])
    Mxx, Mxy, Myy = T.body_mass
    M[0][0] = M[0][0] + Mxx
    M[0][1] = M[0][1] + Mxy
    M[1][1] = M[1][1] + Myy
    M[2][2] = M[2][2] + fish.body.yaw_inertia
    em = fish.actuator.torque_driven  # static: each kind compiles its own RHS
    if em:  # the rotor magnet turns with the absolute angle psi + phi_0
        J_r = fish.actuator.rotor_inertia
        M[2][2], M[2][3], M[3][3] = M[2][2] + J_r, M[2][3] + J_r, M[3][3] + J_r
    for p_ in range(n):
        for q_ in range(p_):
            M[p_][q_] = M[q_][p_]

    Q = [T.body_force[0] + sum(Fx), T.body_force[1] + sum(Fy)]
    Q.append(T.body_force[2] + sum(Fy[i] * rx[i] - Fx[i] * ry[i] + Fm[i] for i in range(N)))
    # joint k: sum over i >= k of F_i . rot90(p_i - p_k) + M_i, by suffix sums
    sx = sy = sm = 0.0
    Q_phi = [None] * N
    for k in reversed(range(N)):
        sx, sy = sx + Fx[k], sy + Fy[k]
        sm = sm + Fy[k] * px[k] - Fx[k] * py[k] + Fm[k]
        Q_phi[k] = sm - px[k] * sy + py[k] * sx
    for k in range(1, N):  # passive springs and dampers
        Q_phi[k] = Q_phi[k] + T.joint_torque[k]
    Q += Q_phi

    if anchored:  # body held fixed: unit rows/columns, zero force, for x, y, psi
        for p_ in range(n):
            for q_ in range(n):
                if p_ < 3 or q_ < 3:
                    M[p_][q_] = 1.0 if p_ == q_ else 0.0
        Q[:3] = [0.0, 0.0, 0.0]

    # unforced accelerations and the response to a unit hinge torque (one factorisation);
    # the hinge torque is then whatever gives the servo's prescribed hinge acceleration
    zero = xp.zeros_like(psi)
    M = [[zero + e for e in row_] for row_ in M]
    Q = [zero + e for e in Q]
    unit = [zero + (1.0 if j == 3 else 0.0) for j in range(n)]
    M, Q = _barrier(xp, (M, Q))
    free, per_torque = cholesky_solve(M, [Q, unit], xp)
    if em:  # command = coil voltage (V)
        torque = fish.actuator.hinge_torque(command, phi[0], dphi[0], free[3], per_torque[3], xp)
    else:  # command = hinge angle (rad)
        demand = fish.actuator.hinge_acceleration(command, phi[0], dphi[0], xp)
        torque = (demand - free[3]) / per_torque[3]
    qdd = [f + torque * g for f, g in zip(free, per_torque)]

    # diagnostics: n_i . (q''-part of the acceleration of p_i) and the segments' angular accelerations
    alpha, normal_acc, a_ = [], [], qdd[2]
    for i in range(N):
        a_ = a_ + qdd[3 + i]
        alpha.append(a_)
        normal_acc.append(sum(h * a for h, a in zip(rows_n[i], qdd) if h is not None))
    return xp.stack(qdd), diagnostics(T, normal_acc, alpha, torque, xp)
