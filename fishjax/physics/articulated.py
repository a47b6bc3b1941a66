"""The fish's equations of motion in O(N): a planar articulated-body recursion (Featherstone).

Same model as ``model.py`` describes (``M(q) q'' = Q``), solved without forming ``M``. The
robot is an unbranched chain: the body (root, floating unless ``anchored``), then segments
0 .. N-1 joined by revolute joints at their base points p_i (joint 0 the actuated hinge).

Planar spatial algebra, every quantity in world axes at a segment's base point p_i:
motion ``a = (a_x, a_y, alpha)`` (acceleration of p_i, angular acceleration), force ``f =
(f_x, f_y, m)`` (force, moment about p_i); power is ``f . a``. Moving the reference point
by ``d`` (parent point to child point): ``a_child = (a_x - alpha d_y, a_y + alpha d_x,
alpha)`` and ``f_parent = (f_x, f_y, m + d_x f_y - d_y f_x)``. A joint's motion axis is
``s = (0, 0, 1)``. Every velocity-product term of the model sits in the per-segment wrenches
``F_i`` of ``model.velocity_terms`` (computed with the convective accelerations A_i), so
the accelerations here are the parts linear in q'' and the recursion has no bias terms:

* segment i: ``f_i = I_i a_i - F_i + X^T f_{i+1}`` (``f_i`` the wrench its joint
  transmits), with the constant inertia about its base (``m_n = m_w + mu``): ``mu L``
  tangential, ``m_n L`` normal, ``m_n L^2/2`` normal-rotation coupling, ``m_n L^3/3``
  rotational (the EM rotor adds to segment 0);
* tip -> hinge: articulated inertia ``I^A_i``, bias ``p^A_i``; each torque-driven joint
  (the N-1 passive ones; also the hinge for the EM actuator) is projected out,
  ``I^a = I^A - U U^T / D``, ``p^a = p^A + U (tau - p^A_m) / D`` with ``U = I^A s``,
  ``D = s^T U`` (its (m, m) entry); only the 2 x 2 force block of ``I^a`` is nonzero;
* servo: the hinge acceleration is prescribed, so segment 0 moves rigidly with the body
  plus a known joint acceleration; EM: the projected hinge is linear in its torque, so
  the body is solved for the free and the per-unit-torque response, which give
  ``free_acc`` and ``per_torque`` of the actuator's ``hinge_torque``;
* the body's 3 x 3 system (Kirchhoff mass plus the fin's articulated inertia) by its
  adjugate (zero accelerations when ``anchored``);
* hinge -> tip: joint accelerations ``q''_i = (tau_i - p^A_m - U . a'_i) / D_i`` from
  the parent's acceleration carried to p_i, and the hinge torque ``s . (I^A_0 a_0 +
  p^A_0)`` for the servo.

Python lists of (*batch) arrays and loops over the static N, elementwise operations only
(no linear algebra, no control flow on values), as in ``model.py``; ``fishjax.physics``
exports ``dynamics`` from here as the public right-hand side.
"""
from __future__ import annotations

import numpy as np

from .model import Fish, diagnostics, velocity_terms


def dynamics(fish: Fish, q, qd, command, xp=np, anchored: bool = False):
    """Accelerations ``q''`` and diagnostics for state ``(q, q')`` and base command (rad).

    ``q, qd``: (3 + N, *batch); fish leaves (core..., *batch) or unbatched; command (*batch).
    Returns ``(qdd, aux)``; ``aux`` holds the fin's total hydrodynamic force on the robot
    (``fin_force``, world frame, (2, *batch), N), the power the fin delivers to the water
    (``water_power``, W), the actuator ``torque`` (N m) and ``actuator_power`` (W).
    ``anchored=True`` holds the body fixed (the "mathematical model" of section 3.2.1).
    The command is the servo's target angle (rad) or the electromagnetic coil's voltage (V):
    the actuator is read only through its interface (``torque_driven``, then
    ``hinge_acceleration(command, phi0, dphi0, xp)`` or ``hinge_torque(command, phi0, dphi0,
    free_acc, per_torque, xp)`` and ``rotor_inertia``), so a new actuator is a new class.
    O(N) articulated-body recursion (module docstring); ``tests/dense_oracle.py`` is the
    dense mass-matrix solve it reproduces.
    """
    T = velocity_terms(fish, q, qd, xp)
    N, L = T.N, T.L
    em = fish.actuator.torque_driven  # static: each kind compiles its own RHS
    tau = T.joint_torque  # passive joints' spring + damper torques (entry 0: the hinge)
    # constant inertias of segment i about its base (per fish)
    muL = [T.mu[i] * L[i] for i in range(N)]
    mwL = [T.m_w[i] * L[i] for i in range(N)]
    mn = [T.m_w[i] + T.mu[i] for i in range(N)]
    mnl2 = [mn[i] * T.l2[i] for i in range(N)]
    mnl3 = [mn[i] * T.l3[i] for i in range(N)]
    # d_i = p_{i+1} - p_i = L_i t_i (segment i's base to its tip)
    dx = [L[i] * T.tx[i] for i in range(N)]
    dy = [L[i] * T.ty[i] for i in range(N)]

    # --- tip -> hinge: articulated inertia (xx, xy, yy, xm, ym, mm) and bias (x, y, m) at
    # p_i. Kept per joint for the outward pass: U = (xm, ym), D = mm and tau - p_m.
    Ux, Uy, D, res = [None] * N, [None] * N, [None] * N, [None] * N
    child = None  # projected 2 x 2 inertia (a, b, c) and bias (f_x, f_y, m) of segment i+1 at p_{i+1}
    for i in reversed(range(N)):
        nx, ny = T.nx[i], T.ny[i]
        Ixx, Ixy, Iyy = muL[i] + mwL[i] * nx * nx, mwL[i] * nx * ny, muL[i] + mwL[i] * ny * ny
        Ixm, Iym, Imm = mnl2[i] * nx, mnl2[i] * ny, mnl3[i]
        if i == 0 and em:  # the rotor magnet turns with segment 0
            Imm = Imm + fish.actuator.rotor_inertia
        px_, py_, pm = -T.Fx[i], -T.Fy[i], -T.Fm[i]
        if child is not None:  # add X^T I^a X and X^T p^a of the child, d = d_i
            a, b, c, fx, fy, m = child
            g, h = b * dx[i] - a * dy[i], c * dx[i] - b * dy[i]
            Ixx, Ixy, Iyy = Ixx + a, Ixy + b, Iyy + c
            Ixm, Iym, Imm = Ixm + g, Iym + h, Imm + (h * dx[i] - g * dy[i])
            px_, py_, pm = px_ + fx, py_ + fy, pm + (m + dx[i] * fy - dy[i] * fx)
        Ux[i], Uy[i], D[i], res[i] = Ixm, Iym, Imm, tau[i] - pm  # hinge (EM): res is torque-free
        if i == 0 and not em:
            break  # servo: the hinge is not projected (its acceleration is prescribed)
        # I^a = I^A - U U^T / D and p^a = p^A + U (tau - p_m) / D, each over the common
        # denominator D: XLA never recomputes a division in its consumers, so each
        # segment's values are computed once (a product by 1 / D would be rebuilt, with
        # the whole chain beyond it, in every fusion that reads it: ~10 % slower at N = 5)
        child = ((Ixx * Imm - Ixm * Ixm) / Imm, (Ixy * Imm - Ixm * Iym) / Imm, (Iyy * Imm - Iym * Iym) / Imm,
                 (px_ * Imm + Ixm * res[i]) / Imm, (py_ * Imm + Iym * res[i]) / Imm, tau[i])

    # --- the body: K a_b = Q_body - X_0^T f_0 with the fin's articulated inertia added to
    # K; X_0 carries the centre of mass to the hinge, d = r_0 = p_0 - (x, y)
    d0x, d0y = T.rx[0], T.ry[0]
    demand = None
    if not em:
        demand = fish.actuator.hinge_acceleration(command, T.phi[0], T.dphi[0], xp)
    if not anchored:
        Mxx, Mxy, Myy = T.body_mass
        if em:  # projected hinge: 2 x 2 block; its wrench is free + torque x (U / D, 1)
            a, b, c, fx, fy, _ = child
            g, h = b * d0x - a * d0y, c * d0x - b * d0y
            Kmm = h * d0x - g * d0y
            kx, ky = Ux[0] / D[0], Uy[0] / D[0]
            rhs = [[T.body_force[0] - fx, T.body_force[1] - fy, T.body_force[2] - (d0x * fy - d0y * fx)],  # free
                   [-kx, -ky, -(1.0 + d0x * ky - d0y * kx)]]  # per unit hinge torque
        else:  # segment 0 rigid on the body, plus the prescribed hinge acceleration
            a, b, c = Ixx, Ixy, Iyy
            g = b * d0x - a * d0y + Ixm
            h = c * d0x - b * d0y + Iym
            Kmm = h * d0x - g * d0y + (Iym * d0x - Ixm * d0y + Imm)
            fx, fy, fm = px_ + Ixm * demand, py_ + Iym * demand, pm + Imm * demand
            rhs = [[T.body_force[0] - fx, T.body_force[1] - fy, T.body_force[2] - (fm + d0x * fy - d0y * fx)]]
        k00, k01, k11 = Mxx + a, Mxy + b, Myy + c
        k02, k12, k22 = g, h, fish.body.yaw_inertia + Kmm
        # closed form: the adjugate of the symmetric 3 x 3 over its determinant
        c00, c01, c02 = k11 * k22 - k12 * k12, k02 * k12 - k01 * k22, k01 * k12 - k02 * k11
        c11, c12, c22 = k00 * k22 - k02 * k02, k01 * k02 - k00 * k12, k00 * k11 - k01 * k01
        det = k00 * c00 + k01 * c01 + k02 * c02
        sols = [((c00 * r0 + c01 * r1 + c02 * r2) / det,
                 (c01 * r0 + c11 * r1 + c12 * r2) / det,
                 (c02 * r0 + c12 * r1 + c22 * r2) / det) for r0, r1, r2 in rhs]
        # the body's accelerations carried to the hinge point p_0
        at_hinge = [(bx - bm * d0y, by + bm * d0x, bm) for bx, by, bm in sols]

    # --- the hinge
    if em:  # torque-driven: hinge acceleration = free_acc + per_torque x torque
        if anchored:
            free_acc, per_torque = res[0] / D[0], 1.0 / D[0]
        else:
            (fax, fay, fam), (pax, pay, pam) = at_hinge
            free_acc = (res[0] - Ux[0] * fax - Uy[0] * fay) / D[0] - fam
            per_torque = (1.0 - Ux[0] * pax - Uy[0] * pay) / D[0] - pam
        torque = fish.actuator.hinge_torque(command, T.phi[0], T.dphi[0], free_acc, per_torque, xp)
        hinge_acc = free_acc + torque * per_torque
        if anchored:
            body_acc, ax, ay, am = [0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        else:
            body_acc = [f + torque * p for f, p in zip(sols[0], sols[1])]
            ax, ay, am = fax + torque * pax, fay + torque * pay, fam + torque * pam
    else:  # prescribed: the torque is what realises it, s . (I^A_0 a_0 + p^A_0)
        hinge_acc = demand
        if anchored:
            body_acc, ax, ay, am = [0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        else:
            body_acc = list(sols[0])
            ax, ay, am = at_hinge[0]
        torque = Ux[0] * ax + Uy[0] * ay + D[0] * (am + demand) - res[0]

    # --- hinge -> tip: (ax, ay, am) is the acceleration of segment i at its base p_i; each
    # joint's from the parent's carried to p_i (the divisions also keep XLA from
    # recomputing the chain in every consumer)
    zero = xp.zeros_like(torque)
    am = am + hinge_acc
    qdd_phi, normal_acc, alpha = [zero + hinge_acc], [T.nx[0] * ax + T.ny[0] * ay], [am]
    for i in range(1, N):
        ax, ay = ax - am * dy[i - 1], ay + am * dx[i - 1]
        am_i = (res[i] - Ux[i] * ax - Uy[i] * ay) / D[i]  # = am + q''_i
        qdd_phi.append(am_i - am)
        am = am_i
        normal_acc.append(T.nx[i] * ax + T.ny[i] * ay)
        alpha.append(am)
    qdd = [zero + e for e in body_acc] if anchored else body_acc
    return xp.stack(qdd + qdd_phi), diagnostics(T, normal_acc, alpha, torque, xp)
