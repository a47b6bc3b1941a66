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

    segment_length: np.ndarray  # l_i, m, shape (N,)
    segment_depth: np.ndarray  # d_i (fin height), m, shape (N,)
    thickness: float  # h, m (material mass only)
    density: float  # fin material density, kg/m^3 (0 = massless fin)
    joint_stiffness: np.ndarray  # K_k, N m/rad, shape (N-1,)
    joint_damping: np.ndarray  # c_k, N m s/rad, shape (N-1,)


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
        return self.fin.segment_length.shape[-1]


# ------------------------------------------------------------------------------- the ODE


def _rot90(v, xp):
    """Rotate 2-vectors (..., 2) by +90 degrees."""
    return xp.stack([-v[..., 1], v[..., 0]], axis=-1)


def _dot(a, b):
    return (a * b).sum(-1)


def cholesky_solve(M, B, xp):
    """Solve M X = B for small SPD M (..., n, n) and B (..., n, m).

    Unrolled over the static size n so it vectorises over any batch axes (a batched LAPACK
    call per 8 x 8 matrix would dominate the step).
    """
    n = M.shape[-1]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = M[..., j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = xp.sqrt(s)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            s = M[..., i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s * inv
    z = [None] * n
    for i in range(n):
        s = B[..., i, :]
        for k in range(i):
            s = s - L[i][k][..., None] * z[k]
        z[i] = s / L[i][i][..., None]
    x = [None] * n
    for i in reversed(range(n)):
        s = z[i]
        for k in range(i + 1, n):
            s = s - L[k][i][..., None] * x[k]
        x[i] = s / L[i][i][..., None]
    return xp.stack(x, axis=-2)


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

    Any leading batch axes are allowed. Returns ``(qdd, aux)`` where ``aux`` holds the fin's
    total hydrodynamic force on the robot (world frame, N), the power the fin delivers to
    the water (W), the actuator torque (N m) and power (W). ``anchored=True`` fixes the body
    (the "mathematical model" of section 3.2.1).
    """
    body, fin = fish.body, fish.fin
    N = fin.segment_length.shape[-1]
    n = 3 + N
    rho = body.water_density
    length, depth = fin.segment_length, fin.segment_depth
    X, psi, phi = q[..., 0:2], q[..., 2], q[..., 3:]
    Xd, r, dphi = qd[..., 0:2], qd[..., 2], qd[..., 3:]

    # --- kinematics of the segment chain
    theta = psi[..., None] + xp.cumsum(phi, axis=-1)  # absolute segment angles
    t = -xp.stack([xp.cos(theta), xp.sin(theta)], axis=-1)  # tangents, base -> tip
    nrm = _rot90(t, xp)  # normals, d t / d theta
    omega = r[..., None] + xp.cumsum(dphi, axis=-1)  # segment angular rates
    e_psi = xp.stack([xp.cos(psi), xp.sin(psi)], axis=-1)
    hinge = X - xp.asarray(body.hinge_offset)[..., None] * e_psi
    steps = length[..., None] * t  # (..., N, 2)
    joints = xp.concatenate([hinge[..., None, :], hinge[..., None, :] + xp.cumsum(steps, axis=-2)], axis=-2)
    base = joints[..., :N, :]  # segment base points (..., N, 2)

    # Jacobians of segment base points (..., N, 2, n) and angles (N, n)
    eye2 = np.broadcast_to(np.eye(2), base.shape[:-1] + (2, 2))
    d_psi = _rot90(base - X[..., None, :], xp)[..., None]  # (..., N, 2, 1)
    lower = np.tril(np.ones((N, N)), -1)  # [i, k] = 1 if k < i
    d_phi = _rot90(base[..., :, None, :] - base[..., None, :, :], xp) * lower[..., None]  # (..., N, N, 2)
    JP = xp.concatenate([eye2, d_psi, xp.swapaxes(d_phi, -1, -2)], axis=-1)
    Jth = np.concatenate([np.zeros((N, 2)), np.ones((N, 1)), np.tril(np.ones((N, N)))], axis=-1)
    G = xp.concatenate([JP, xp.broadcast_to(Jth[:, None, :], JP.shape[:-2] + (1, n))], axis=-2)  # (..., N, 3, n)

    V = (JP * qd[..., None, None, :]).sum(-1)  # base point velocities (..., N, 2)
    # convective accelerations of the base points: hinge a r^2 e_psi, then -l w^2 t per link
    a_hinge = (body.hinge_offset * r * r)[..., None] * e_psi
    centripetal = -(length * omega * omega)[..., None] * t
    A_conv = a_hinge[..., None, :] + xp.cumsum(centripetal, axis=-2) - centripetal

    # --- per-segment inertia K (..., N, 3, 3) in (base point, angle) coordinates
    m_added = 0.25 * np.pi * rho * depth * depth  # Lighthill added mass per length, kg/m
    mu = fin.density * depth * fin.thickness  # material mass per length, kg/m
    l1, l2, l3 = length, 0.5 * length**2, length**3 / 3.0

    def segment_inertia(line_mass, nn):
        a = (line_mass * l1)[..., None, None] * nn
        b = (line_mass * l2)[..., None] * nrm
        c = (line_mass * l3)[..., None, None]
        top = xp.concatenate([a, b[..., :, None]], axis=-1)
        bottom = xp.concatenate([b, c[..., 0]], axis=-1)[..., None, :]
        return xp.concatenate([top, bottom], axis=-2)

    K_water = segment_inertia(m_added, nrm[..., :, None] * nrm[..., None, :])
    K_solid = segment_inertia(mu, eye2)

    # --- velocity-dependent wrenches (force, moment about base) per segment, (..., N, 3)
    vt, vn = _dot(V, t), _dot(V, nrm)
    a0 = _dot(A_conv, nrm) - omega * vt
    F_water = -m_added[..., None] * (
        (a0 * l1)[..., None] * nrm - (omega * (vn * l1 + omega * l2))[..., None] * t
    )
    M_water = -m_added * a0 * l2
    F_solid = -mu[..., None] * (l1[..., None] * A_conv - (omega * omega * l2)[..., None] * t)
    M_solid = -mu * l2 * _dot(A_conv, nrm)
    # tip force of eq. 3.2 at the end of the last segment (m_hat = t, the posterior tangent)
    v_perp = vn[..., -1] + length[..., -1] * omega[..., -1]
    v_par = vt[..., -1]
    m_tip = m_added[..., -1]
    f_tip = (-0.5 * m_tip * v_perp**2)[..., None] * t[..., -1, :] + (m_tip * v_perp * v_par)[..., None] * nrm[..., -1, :]
    tip_wrench = xp.concatenate([f_tip, (length[..., -1] * m_tip * v_perp * v_par)[..., None]], axis=-1)
    last = np.arange(N) == N - 1
    W_water = xp.concatenate([F_water, M_water[..., None]], axis=-1) + last[:, None] * tip_wrench[..., None, :]
    W_solid = xp.concatenate([F_solid, M_solid[..., None]], axis=-1)

    # --- assemble M q'' = Q
    K = K_water + K_solid
    KG = (K[..., :, :, :, None] * G[..., :, None, :, :]).sum(-2)  # (..., N, 3, n)
    M_fin = (G[..., :, :, :, None] * KG[..., :, :, None, :]).sum((-4, -3))
    Q_fin = (G * (W_water + W_solid)[..., None]).sum((-3, -2))

    # body: Kirchhoff equations written in world coordinates (model-notes §1)
    c, s = xp.cos(psi), xp.sin(psi)
    u = c * Xd[..., 0] + s * Xd[..., 1]
    v = -s * Xd[..., 0] + c * Xd[..., 1]
    m1, m2, J3 = body.surge_mass, body.sway_mass, body.yaw_inertia
    speed = xp.sqrt(u * u + v * v + 1e-30)
    half_rho_S = 0.5 * rho * body.wetted_area
    # drag opposes V; lift is perpendicular to V and resists sideslip. sin(b)cos(b) = uv/|V|^2
    # replaces the small-angle beta so the force is smooth and mirror-symmetric for any V.
    lift = half_rho_S * body.lift_coefficient * u * v / speed
    Fu = -half_rho_S * body.drag_coefficient * speed * u + lift * v - (m1 - m2) * r * v
    Fv = -half_rho_S * body.drag_coefficient * speed * v - lift * u - (m1 - m2) * r * u
    Mz = -body.yaw_drag * r * xp.abs(r) + (m1 - m2) * u * v
    Q_body = xp.stack([c * Fu - s * Fv, s * Fu + c * Fv, Mz], axis=-1)
    zero = xp.zeros_like(c)
    M_body = xp.stack(
        [
            xp.stack([m1 * c * c + m2 * s * s, (m1 - m2) * c * s, zero], axis=-1),
            xp.stack([(m1 - m2) * c * s, m1 * s * s + m2 * c * c, zero], axis=-1),
            xp.stack([zero, zero, J3 + zero], axis=-1),
        ],
        axis=-2,
    )
    pad = [(0, 0)] * (M_body.ndim - 2)
    M = M_fin + xp.pad(M_body, pad + [(0, N), (0, N)])
    Q = Q_fin + xp.pad(Q_body, pad + [(0, N)])

    # passive joints: springs and dampers between segments
    passive = -fin.joint_stiffness * phi[..., 1:] - fin.joint_damping * dphi[..., 1:]
    Q = Q + xp.pad(passive, pad + [(4, 0)])

    if anchored:  # body held fixed: unit rows/columns, zero force, for x, y, psi
        is_body = np.arange(n) < 3
        fixed = is_body[:, None] | is_body[None, :]
        M = xp.where(fixed, np.eye(n), M)
        Q = xp.where(is_body, 0.0, Q)

    # solve for the unforced accelerations and the response to a unit hinge torque at once
    unit = xp.broadcast_to(np.eye(n)[3], Q.shape)
    X = cholesky_solve(M, xp.stack([Q, unit], axis=-1), xp)
    torque = servo_torque(fish.servo, command, phi[..., 0], dphi[..., 0], 1.0 / X[..., 3, 1], xp)
    qdd = X[..., 0] + torque[..., None] * X[..., 1]

    # diagnostics: full Lighthill wrenches including their acceleration part
    acc = (G * qdd[..., None, None, :]).sum(-1)  # (..., N, 3) base accel + angular accel
    W_total = W_water - (K_water * acc[..., None, :, ]).sum(-1)
    fin_force = W_total[..., :2].sum(-2)
    water_power = -(_dot(W_total[..., :2], V) + W_total[..., 2] * omega).sum(-1)
    aux = dict(
        fin_force=fin_force,
        water_power=water_power,
        torque=torque,
        actuator_power=torque * dphi[..., 0],
    )
    return qdd, aux
