"""Planar robotic fish with an N-segment flexible caudal fin: parameters and the ODE.

Generalised coordinates ``q = (x, y, psi, phi_0 .. phi_{N-1})`` (world frame, m and rad):
body centre of mass, heading, and the fin joint angles, each relative to the previous
segment (``phi_0`` is the actuated base hinge). The equations of motion are

    M(q) q'' = Q(t, q, q')

with ``M`` the body's rigid + added-mass inertia (Kirchhoff form, model-notes §1) plus the
fin's material inertia plus the acceleration part of Lighthill's reactive force (eq. 3.1,
an added mass ``m = pi/4 rho d^2`` per unit length acting normal to each segment), and
``Q`` holding every velocity-dependent term: Lighthill's remaining terms and the tip force
(eq. 3.2), body drag, lift and drag moment, joint springs and dampers, and the actuator
torque. The reactive force is integrated exactly along each rigid segment (it is linear in
the arc length), so no finite differences or delays appear: one explicit ODE.

The right-hand side is written once against a NumPy-like namespace ``xp`` with any
leading batch axes, so the same source runs as the JAX simulator (``xp = jax.numpy``)
and as the batched NumPy twin used by the benchmark.
"""
from __future__ import annotations

import numpy as np
from flax import struct

# ----------------------------------------------------------------------------- parameters


@struct.dataclass
class Body:
    """Rigid body with added mass (model-notes §1). SI units."""

    surge_mass: float  # m1 = body mass + surge added mass, kg
    sway_mass: float  # m2 = body mass + sway added mass, kg
    yaw_inertia: float  # J3 = body yaw inertia + added yaw inertia, kg m^2
    wetted_area: float  # S, reference area of drag and lift, m^2
    drag_coefficient: float  # C_D, -
    lift_coefficient: float  # C_L, per rad of sideslip
    yaw_drag: float  # K_D in M_D = -K_D r |r|, kg m^2 (N m s^2)
    hinge_offset: float  # distance from centre of mass back to the fin hinge, m
    water_density: float = 1000.0  # rho, kg/m^3


@struct.dataclass
class Fin:
    """Caudal fin of N rigid segments joined by N-1 torsional springs and dampers.

    Segment arrays have a trailing axis of length N (segment 0 at the body), joint arrays of
    length N-1 (joint k joins segment k to segment k+1).
    """

    segment_length: np.ndarray = struct.field(metadata={"rank": 1})  # l_i, m, shape (N,)
    segment_depth: np.ndarray = struct.field(metadata={"rank": 1})  # d_i (fin height), m, (N,)
    thickness: float  # h, m (material mass only)
    density: float  # fin material density, kg/m^3 (0 = massless fin)
    joint_stiffness: np.ndarray = struct.field(metadata={"rank": 1})  # K_k, N m/rad, (N-1,)
    joint_damping: np.ndarray = struct.field(metadata={"rank": 1})  # c_k, N m s/rad, (N-1,)


@struct.dataclass
class Servo:
    """Position servo at the fin base (chapter 3.1.2).

    A velocity loop of time constant ``velocity_time_constant`` tracks the rate demand
    ``clip((clip(command, +-angle_limit) - phi_0) / position_time_constant, +-rate_limit)``;
    its torque is scaled by the current hinge inertia, so the servo has the same bandwidth
    for any fin (a servo strong enough for the fin, as the dissertation assumes).
    """

    angle_limit: float = float(np.deg2rad(55.0))  # rad (±55 degrees, chapter 3.1.2)
    rate_limit: float = float(2 * np.pi)  # rad/s (1 rev/s, chapter 3.1.2)
    velocity_time_constant: float = 0.005  # s (ours: a fast hobby servo)
    position_time_constant: float = 0.010  # s (ours: 2x the velocity loop, zeta = 0.71)


@struct.dataclass
class Fish:
    """A complete robot: body, fin and actuator."""

    body: Body
    fin: Fin
    servo: Servo

    @property
    def n_segments(self) -> int:
        return self.fin.segment_length.shape[0]


# ------------------------------------------------------------------------------- the ODE
#
# Layout: components first, batch last. A state q has shape (3 + N, *batch), a segment
# array (N, *batch), a Jacobian row block (N, 3 + N, *batch). With the batch axis minor,
# every elementwise operation is a contiguous vector operation over the batch, which is
# what XLA (and NumPy) vectorise well; vmap would put the batch axis first.

_GAUSS = (0.5 - 0.5 / np.sqrt(3.0), 0.5 + 0.5 / np.sqrt(3.0))  # 2-point Gauss nodes on [0, 1]


def cholesky_solve(M, rhs, xp):
    """Solve ``M x = b`` for each b in ``rhs``; M (n, n, *batch) is small and SPD.

    Unrolled over the static size n so it vectorises over the batch (a batched LAPACK
    call per 8 x 8 matrix would dominate the step). Returns a list of (n, *batch) arrays.
    """
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        acc = M[j, j]
        for k in range(j):
            acc = acc - L[j][k] * L[j][k]
        L[j][j] = xp.sqrt(acc)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc = acc - L[i][k] * L[j][k]
            L[i][j] = acc * inv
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
        out.append(xp.stack(x))
    return out


def servo_torque(servo: Servo, command, phi0, dphi0, hinge_inertia, xp):
    """Servo torque on the base hinge, N m (command and phi0 in rad, dphi0 in rad/s).

    ``hinge_inertia`` is the apparent inertia at the hinge, 1 / (M^-1)_hinge (kg m^2), so
    the velocity loop closes with the time constant ``velocity_time_constant`` whatever the
    fin, body and water load.
    """
    target = xp.clip(command, -servo.angle_limit, servo.angle_limit)
    rate = xp.clip((target - phi0) / servo.position_time_constant, -servo.rate_limit, servo.rate_limit)
    return hinge_inertia / servo.velocity_time_constant * (rate - dphi0)


def dynamics(fish: Fish, q, qd, command, xp=np, anchored: bool = False):
    """Accelerations ``q''`` and diagnostics for state ``(q, q')`` and base command (rad).

    ``q, qd``: (3 + N, *batch); fish leaves (core..., *batch) or unbatched; command (*batch).
    Returns ``(qdd, aux)``; ``aux`` holds the fin's total hydrodynamic force on the robot
    (``fin_force``, world frame, (2, *batch), N), the power the fin delivers to the water
    (W), the actuator torque (N m) and power (W). ``anchored=True`` holds the body fixed
    (the "mathematical model" of section 3.2.1).
    """
    body, fin = fish.body, fish.fin
    l, depth = fin.segment_length, fin.segment_depth
    N = l.shape[0]
    n = 3 + N
    extra = (1,) * (q.ndim - 1)  # broadcast constants over the batch axes
    rho = body.water_density
    x, y, psi, phi = q[0], q[1], q[2], q[3:]
    xd, yd, r, dphi = qd[0], qd[1], qd[2], qd[3:]

    # --- kinematics of the segment chain (tangent t points base -> tip, n = rot90(t))
    theta = psi + xp.cumsum(phi, axis=0)
    tx, ty = -xp.cos(theta), -xp.sin(theta)
    nx, ny = -ty, tx
    omega = r + xp.cumsum(dphi, axis=0)
    cp, sp = xp.cos(psi), xp.sin(psi)
    a = body.hinge_offset
    stepx, stepy = l * tx, l * ty
    px = x - a * cp + xp.cumsum(stepx, axis=0) - stepx  # segment base points
    py = y - a * sp + xp.cumsum(stepy, axis=0) - stepy
    rx, ry = px - x, py - y
    lower = np.tril(np.ones((N, N)), -1).reshape((N, N) + extra)  # [i, k] = 1 if k < i
    upto = np.tril(np.ones((N, N))).reshape((N, N) + extra)  # [i, k] = 1 if k <= i
    dpx = -(py[:, None] - py[None, :]) * lower  # d p_i / d phi_k, (N, N, *batch)
    dpy = (px[:, None] - px[None, :]) * lower
    Vx = xd - ry * r + (dpx * dphi[None]).sum(1)
    Vy = yd + rx * r + (dpy * dphi[None]).sum(1)
    # convective accelerations of the base points: a r^2 e_psi at the hinge, -l w^2 t per link
    cx, cy = -l * omega**2 * tx, -l * omega**2 * ty
    Ax = a * r * r * cp + xp.cumsum(cx, axis=0) - cx
    Ay = a * r * r * sp + xp.cumsum(cy, axis=0) - cy

    # --- Jacobian rows: normal (n . dp/dq at the base, plus s dtheta/dq) and tangential
    ones, zeros = xp.ones_like(nx), xp.zeros_like(nx)

    def rows(ux, uy):  # u . dp_i/dq for unit vectors u_i, (N, n, *batch)
        head = xp.stack([ux, uy, uy * rx - ux * ry], axis=1)
        return xp.concatenate([head, ux[:, None] * dpx + uy[:, None] * dpy], axis=1)

    h_n = rows(nx, ny)
    h_t = rows(tx, ty)
    e_theta = np.concatenate([np.zeros((N, 2)), np.ones((N, 1)), np.tril(np.ones((N, N)))], 1)
    e_theta = e_theta.reshape((N, n) + extra)

    # --- mass matrix: body (Kirchhoff, world frame) + fin material + Lighthill added mass
    m_w = 0.25 * np.pi * rho * depth**2  # Lighthill added mass per length, kg/m
    mu = fin.density * fin.thickness * depth  # material mass per length, kg/m
    l2, l3 = 0.5 * l * l, l**3 / 3.0
    m1, m2, J3 = body.surge_mass, body.sway_mass, body.yaw_inertia
    # normal motion carries m_w + mu, tangential motion mu; the normal integral over the
    # segment is exact with 2 Gauss points (its integrand is quadratic in arc length s)
    h_gauss = xp.concatenate([h_n + (g * l)[:, None] * e_theta for g in _GAUSS], axis=0)
    coef = xp.concatenate([0.5 * (m_w + mu) * l] * 2 + [mu * l * ones], axis=0)
    h_all = xp.concatenate([h_gauss, h_t], axis=0)
    M = (coef[:, None, None] * h_all[:, :, None] * h_all[:, None, :]).sum(0)
    zero = xp.zeros_like(cp)
    m_body = xp.stack(
        [
            xp.stack([m1 * cp * cp + m2 * sp * sp, (m1 - m2) * cp * sp, zero]),
            xp.stack([(m1 - m2) * cp * sp, m1 * sp * sp + m2 * cp * cp, zero]),
            xp.stack([zero, zero, J3 + zero]),
        ]
    )
    pad_batch = [(0, 0)] * (q.ndim - 1)
    M = M + xp.pad(m_body, [(0, N), (0, N)] + pad_batch)

    # --- velocity-dependent wrenches per segment (force at the base point, moment about it)
    vt, vn = Vx * tx + Vy * ty, Vx * nx + Vy * ny
    An = Ax * nx + Ay * ny
    a0 = An - omega * vt
    lateral = omega * (vn * l + omega * l2)
    Fx = -m_w * (a0 * l * nx - lateral * tx) - mu * (l * Ax - omega**2 * l2 * tx)
    Fy = -m_w * (a0 * l * ny - lateral * ty) - mu * (l * Ay - omega**2 * l2 * ty)
    Mo = -m_w * a0 * l2 - mu * l2 * An
    # tip force of eq. 3.2 at the end of the last segment (m_hat = t, the posterior tangent)
    v_perp = vn[-1] + l[-1] * omega[-1]
    v_par = vt[-1]
    m_tip = m_w[-1]
    tip_t, tip_n = -0.5 * m_tip * v_perp**2, m_tip * v_perp * v_par
    last = (np.arange(N) == N - 1).reshape((N,) + extra)
    Fx = Fx + last * (tip_t * tx[-1] + tip_n * nx[-1])
    Fy = Fy + last * (tip_t * ty[-1] + tip_n * ny[-1])
    Mo = Mo + last * (l[-1] * tip_n)
    # generalised forces: sum_i F_i . dp_i/dq + M_i dtheta_i/dq
    Q_phi = (Fx[:, None] * dpx + Fy[:, None] * dpy + Mo[:, None] * upto).sum(0)

    # body: drag opposes V; lift is perpendicular to V and resists sideslip, with
    # sin(beta)cos(beta) = uv/|V|^2 in place of beta so it is smooth and mirror-symmetric
    u, v = cp * xd + sp * yd, -sp * xd + cp * yd
    speed = xp.sqrt(u * u + v * v + 1e-30)
    half_rho_S = 0.5 * rho * body.wetted_area
    lift = half_rho_S * body.lift_coefficient * u * v / speed
    Fu = -half_rho_S * body.drag_coefficient * speed * u + lift * v - (m1 - m2) * r * v
    Fv = -half_rho_S * body.drag_coefficient * speed * v - lift * u - (m1 - m2) * r * u
    Mz = -body.yaw_drag * r * xp.abs(r) + (m1 - m2) * u * v
    passive = -fin.joint_stiffness * phi[1:] - fin.joint_damping * dphi[1:]
    Q = xp.concatenate(
        [
            (cp * Fu - sp * Fv + Fx.sum(0))[None],
            (sp * Fu + cp * Fv + Fy.sum(0))[None],
            (Mz + (Fy * rx - Fx * ry + Mo).sum(0))[None],
            Q_phi[:1],
            Q_phi[1:] + passive,
        ]
    )

    if anchored:  # body held fixed: unit rows/columns, zero force, for x, y, psi
        is_body = np.arange(n) < 3
        fixed = (is_body[:, None] | is_body[None, :]).reshape((n, n) + extra)
        M = xp.where(fixed, np.eye(n).reshape((n, n) + extra), M)
        Q = xp.where(is_body.reshape((n,) + extra), 0.0, Q)

    # unforced accelerations and the response to a unit hinge torque, one factorisation
    unit = xp.broadcast_to(np.eye(n)[3].reshape((n,) + extra), Q.shape)
    free, per_torque = cholesky_solve(M, [Q, unit], xp)
    torque = servo_torque(fish.servo, command, phi[0], dphi[0], 1.0 / per_torque[3], xp)
    qdd = free + torque * per_torque

    # diagnostics: Lighthill wrenches including their acceleration part
    An_acc = (h_n * qdd[None]).sum(1)
    alpha = qdd[2] + xp.cumsum(qdd[3:], axis=0)
    push = -m_w * (l * An_acc + l2 * alpha)
    Wx = Fx + mu * (l * Ax - omega**2 * l2 * tx) + push * nx  # water part only
    Wy = Fy + mu * (l * Ay - omega**2 * l2 * ty) + push * ny
    Wm = Mo + mu * l2 * An - m_w * (l2 * An_acc + l3 * alpha)
    aux = dict(
        fin_force=xp.stack([Wx.sum(0), Wy.sum(0)]),
        water_power=-(Wx * Vx + Wy * Vy + Wm * omega).sum(0),
        torque=torque,
        actuator_power=torque * dphi[0],
    )
    return qdd, aux
