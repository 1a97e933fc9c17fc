"""Quadrotor helix tracking (thesis §5-1-8): ``quadrotor-cost`` (MDP) and ``quadrotor-safe`` (CMDP).

Source: the thesis ports the open-source Crazyflie MATLAB simulator (github.com/yrlu/quadrotor)
into a gym env; the constants and the step below follow that simulator and the thesis env code
as described in ``docs/notes.md`` §2.9 ("notes §2.9").

Model (all SI units, float32):

- Crazyflie 2.0 rigid body: m = 0.030 kg, g = 9.81 m/s², I = diag(1.43e-5, 1.43e-5, 2.89e-5)
  kg·m², arm length L = 0.046 m (notes §2.9).
- Sim state x (13): position p (3), velocity v (3), quaternion q = (w, x, y, z), body rates
  ω = (p, q, r).
- Inner PD controller (yrlu ``controller.m``): the policy picks the desired state as an offset
  of the CURRENT state, p_des = p + Δp, v_des = v + Δv (thesis §5-1-8); the desired
  acceleration feed-forward and desired yaw / yaw rate are 0 (as the thesis code).
  a_cmd = Kd (v_des - v) + Kp (p_des - p) with Kp = (15, 15, 30), Kd = (12, 12, 10);
  φ_des = (a_x sin ψ_des - a_y cos ψ_des) / g, θ_des = (a_x cos ψ_des + a_y sin ψ_des) / g,
  F = m (g + a_z), M = I [K_dM (ω_des - ω) + K_pM (euler_des - euler)], K_pM = 3000,
  K_dM = 300 (notes §2.9).
- Rotor limits (yrlu ``quadEOM_readonly.m``): (F, M_x, M_y) is mixed into four rotor thrusts
  f = A [F, M_x, M_y], clamped to [0.05 mg/4, 2.5 mg/4], and mixed back F = Σf,
  (M_x, M_y) = (L (f2 - f4), L (f3 - f1)); M_z passes unclamped.
- Rigid-body equations: v̇ = (wRb [0, 0, F] - [0, 0, m g]) / m with wRb = QuatToRot(q)ᵀ,
  q̇ = -½ Ω(ω) q + K_q (1 - |q|²) q with quaternion-normalisation gain K_q = 2,
  ω̇ = I⁻¹ (M - ω × I ω). Explicit Euler, dt = 0.005 s (notes §2.9).
- Action: policy a ∈ [-1, 1]⁶ → (Δp, Δv) = a · (0.1, 0.1, 0.04, 0.1, 0.1, 0.04) (the code's
  bound 2·(0.05, 0.05, 0.02, ...); the CPO-only ``modify_action_scale`` is not reproduced).
  ``params.disturbance`` ([6], default 0) is added to this physical offset after clipping;
  :meth:`QuadrotorEnv.disturbance_direction` is -sign(a) (notes §3, action-disturbed envs).
- Reference: helix of radius 5 m; its angle follows a trapezoidal angular-velocity profile
  from 0 to 2π over 12 s (``tj_from_line``), z rises 2.5/(2π) m per rad; after 12 s the
  target holds (5, 0, 2.5). Written as s(τ) = 2τ² (τ < ½), 1 - 2(1-τ)² (τ ≥ ½), τ = t/12,
  target = (R cos(2π s), R sin(2π s), 2.5 s). Start: p = (5, 0, 0) at rest, level
  (deterministic: the reset key is unused, as in the code).
- Observation (16): [p (3), v (3), q (4), ω (3), target(t + dt) (3)] — the code's 16-D state.
  The thesis lists 15 entries "[x..ż, p, q, r, ṗ, q̇, ṙ, target]" ambiguously (no quaternion);
  we keep the code's layout, which is what its networks saw.
- Signals, with d = |p' - target(t)| (post-step position vs the target of the step's start
  time, as the code's ``Circle_tracking``):
  ``quadrotor-cost``: cost c = d (thesis eq. 5-14), reward = -c, safety cost 0.
  ``quadrotor-safe``: reward r = 1 - d (eq. 5-15), cost = d, safety cost
  b = 100 · max(z' - 0.8 · 0.5, 0) (eq. 5-16), ``info["violation"]`` = [z' > 0.5].
  Eq. 5-16 prints |x| but the text says the constraint is on the z-axis position (< 0.5);
  we use z. The code's form, b = 100 |z'| if z' ≥ 0.3 else 0 (violation z' ≥ 0.3), is the
  variant ``params.code_safety_cost = 1``.
- Termination: tracking error > 0.1 m. The thesis says "the current position is too far from
  the target"; the code checks the PRE-step position against target(t), which is our default
  (``params.pre_step_termination = 1``); ``0`` checks |p' - target(t + dt)| instead.
  A non-finite state or action also terminates (NaN policy of ``envs_jax.base``).
- The thesis says "for MDP task, the target position is 0"; taken literally (target at the
  origin, start at (5, 0, 0), 0.1 m termination radius) every episode would end at step 1, so
  both tasks track the helix, as both of the code's variants do.
- The safe task conflicts by construction: the helix climbs past z = 0.5 at ≈ 1.26 rad, so a
  policy must trade termination against violations (notes §2.9 remark on the code's 0.3).
- Feasibility (measured, ``tests/envs/test_quadrotor.py``): the offset bounds cap the PD's
  commanded acceleration at Kp·0.1 + Kd·0.1 = 2.7 m/s² per horizontal axis, while the helix
  needs R ω² > 2.7 m/s² after ≈ 4.2 s (5.5 m/s² at 6 s). So no policy tracks the whole 12 s
  helix; a hand-written feed-forward tracker survives ≈ 760 steps (and the full 2000 on a
  40 s helix, ``helix_time=40``, within 1 cm). This is a property of the original task.
- Horizon: 2000 steps (thesis §5-1-8).

Checked by ``tests/envs/test_quadrotor.py`` (hover under the inner PD controller, a hand
tracking policy following the whole helix, hand-computed costs) and
``tests/envs/test_contract.py``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.base import Box, EnvState, check_action, f32, make_state, sanitize_action

OBS_SIZE = 16
ACTION_SIZE = 6
INFO_KEYS = ("violation", "nan_action", "tracking_error", "z")


class QuadrotorParams(NamedTuple):
    """Physical, controller, reference and task constants (float32 arrays; notes §2.9)."""

    mass: jax.Array  # [] kg
    gravity: jax.Array  # [] m/s^2
    inertia: jax.Array  # [3] diagonal of I, kg m^2
    arm_length: jax.Array  # [] m
    min_thrust_ratio: jax.Array  # [] total-thrust floor / (m g), per rotor /4
    max_thrust_ratio: jax.Array  # [] total-thrust ceiling / (m g), per rotor /4
    kp: jax.Array  # [3] position gains
    kd: jax.Array  # [3] velocity gains
    kp_attitude: jax.Array  # [] attitude proportional gain K_pM
    kd_attitude: jax.Array  # [] body-rate gain K_dM
    quat_gain: jax.Array  # [] quaternion normalisation gain K_q
    dt: jax.Array  # [] s, explicit Euler step
    action_high: jax.Array  # [6] physical offset bound (dp, dv)
    helix_radius: jax.Array  # [] m
    helix_angle: jax.Array  # [] rad swept by the reference
    helix_height: jax.Array  # [] m risen by the reference
    helix_time: jax.Array  # [] s to sweep the helix
    tracking_limit: jax.Array  # [] m, termination radius
    pre_step_termination: jax.Array  # [] 1: code (pre-step check), 0: post-step check
    z_limit: jax.Array  # [] m, z constraint of the safe task
    safety_margin: jax.Array  # [] b starts at safety_margin * z_limit (eq. 5-16)
    safety_scale: jax.Array  # [] eq. 5-16's factor 100
    code_safety_cost: jax.Array  # [] 1: the code's 100|z| if z >= code_safety_z
    code_safety_z: jax.Array  # [] m, the code's threshold 0.3
    disturbance: jax.Array  # [6] added to the physical action offset


def default_params() -> QuadrotorParams:
    """Thesis §5-1-8 / notes §2.9 defaults."""
    return QuadrotorParams(
        mass=f32(0.030),
        gravity=f32(9.81),
        inertia=f32([1.43e-5, 1.43e-5, 2.89e-5]),
        arm_length=f32(0.046),
        min_thrust_ratio=f32(0.05),
        max_thrust_ratio=f32(2.5),
        kp=f32([15.0, 15.0, 30.0]),
        kd=f32([12.0, 12.0, 10.0]),
        kp_attitude=f32(3000.0),
        kd_attitude=f32(300.0),
        quat_gain=f32(2.0),
        dt=f32(0.005),
        action_high=f32([0.1, 0.1, 0.04, 0.1, 0.1, 0.04]),
        helix_radius=f32(5.0),
        helix_angle=f32(2.0 * np.pi),
        helix_height=f32(2.5),
        helix_time=f32(12.0),
        tracking_limit=f32(0.1),
        pre_step_termination=f32(1.0),
        z_limit=f32(0.5),
        safety_margin=f32(0.8),
        safety_scale=f32(100.0),
        code_safety_cost=f32(0.0),
        code_safety_z=f32(0.3),
        disturbance=jnp.zeros(ACTION_SIZE, jnp.float32),
    )


def quat_to_rot(q: jax.Array) -> jax.Array:
    """yrlu ``QuatToRot``: R = I + 2 Q̂² + 2 q_w Q̂ of the normalised q ([4] -> [3, 3]).

    The simulator names this matrix bRw and uses its transpose to map body thrust to world.
    """
    q = q / jnp.sqrt(jnp.sum(q * q))
    w, x, y, z = q[0], q[1], q[2], q[3]
    zero = jnp.zeros_like(w)
    qhat = jnp.array([[zero, -z, y], [z, zero, -x], [-y, x, zero]])
    return jnp.eye(3, dtype=q.dtype) + 2.0 * qhat @ qhat + 2.0 * w * qhat


def rot_to_rpy_zxy(rot: jax.Array) -> jax.Array:
    """yrlu ``RotToRPY_ZXY``: (roll φ, pitch θ, yaw ψ) of a bRw matrix ([3, 3] -> [3]).

    φ = asin(R₂₃), θ = atan2(-R₁₃, R₃₃), ψ = atan2(-R₂₁, R₂₂); the original divides both
    atan2 arguments by cos φ > 0, which leaves the angle unchanged, so we skip it.
    """
    phi = jnp.arcsin(jnp.clip(rot[1, 2], -1.0, 1.0))
    theta = jnp.arctan2(-rot[0, 2], rot[2, 2])
    psi = jnp.arctan2(-rot[1, 0], rot[1, 1])
    return jnp.stack([phi, theta, psi])


def reference(time: jax.Array, params: QuadrotorParams) -> jax.Array:
    """Helix target position at ``time`` seconds ([] -> [3]); yrlu ``circle.m`` (notes §2.9)."""
    tau = jnp.clip(time / jnp.maximum(params.helix_time, 1e-6), 0.0, 1.0)
    s = jnp.where(tau < 0.5, 2.0 * tau**2, 1.0 - 2.0 * (1.0 - tau) ** 2)
    angle = params.helix_angle * s
    radius = params.helix_radius
    return jnp.stack([radius * jnp.cos(angle), radius * jnp.sin(angle), params.helix_height * s])


def pd_controller(
    x: jax.Array, pos_des: jax.Array, vel_des: jax.Array, params: QuadrotorParams
) -> tuple[jax.Array, jax.Array]:
    """Inner PD controller (yrlu ``controller.m``), desired acc, yaw and yaw rate 0.

    Args:
        x: ``[13]`` sim state.
        pos_des: ``[3]`` desired position.
        vel_des: ``[3]`` desired velocity.

    Returns:
        ``(F [], M [3])`` commanded total thrust (N) and body moments (N m).
    """
    acc = params.kd * (vel_des - x[3:6]) + params.kp * (pos_des - x[0:3])
    # yaw_des = 0: phi_des = -a_y / g, theta_des = a_x / g
    euler_des = jnp.stack([-acc[1], acc[0], jnp.zeros_like(acc[0])]) / params.gravity
    euler = rot_to_rpy_zxy(quat_to_rot(x[6:10]))
    force = params.mass * (params.gravity + acc[2])
    moment = params.inertia * (
        params.kd_attitude * (0.0 - x[10:13]) + params.kp_attitude * (euler_des - euler)
    )
    return force, moment


def clamp_rotors(
    force: jax.Array, moment: jax.Array, params: QuadrotorParams
) -> tuple[jax.Array, jax.Array]:
    """Mix (F, M_x, M_y) to four rotor thrusts, clamp per rotor, mix back (``quadEOM``).

    Rotor thrusts f = A [F, M_x, M_y] with A rows (¼, 0, -1/2L), (¼, 1/2L, 0), (¼, 0, 1/2L),
    (¼, -1/2L, 0), clamped to [min_ratio, max_ratio] · m g / 4. M_z is not limited.
    """
    half_inv_l = 0.5 / params.arm_length
    thrusts = jnp.stack(
        [
            0.25 * force - half_inv_l * moment[1],
            0.25 * force + half_inv_l * moment[0],
            0.25 * force + half_inv_l * moment[1],
            0.25 * force - half_inv_l * moment[0],
        ]
    )
    weight = params.mass * params.gravity
    thrusts = jnp.clip(
        thrusts, params.min_thrust_ratio * weight / 4.0, params.max_thrust_ratio * weight / 4.0
    )
    arm = params.arm_length
    force = jnp.sum(thrusts)
    moment = jnp.stack(
        [arm * (thrusts[1] - thrusts[3]), arm * (thrusts[2] - thrusts[0]), moment[2]]
    )
    return force, moment


def dynamics(x: jax.Array, force, moment, params: QuadrotorParams) -> jax.Array:
    """State derivative ẋ ([13]) of the rotor-limited rigid body (``quadEOM_readonly``)."""
    force, moment = clamp_rotors(force, moment, params)
    vel, quat, omega = x[3:6], x[6:10], x[10:13]
    w_r_b = quat_to_rot(quat).T
    accel = (w_r_b[:, 2] * force) / params.mass - jnp.stack([0.0, 0.0, params.gravity])
    p, q, r = omega[0], omega[1], omega[2]
    zero = jnp.zeros_like(p)
    big_omega = jnp.array(
        [[zero, -p, -q, -r], [p, zero, -r, q], [q, r, zero, -p], [r, -q, p, zero]]
    )
    quat_error = 1.0 - jnp.sum(quat * quat)
    quat_dot = -0.5 * big_omega @ quat + params.quat_gain * quat_error * quat
    omega_dot = (moment - jnp.cross(omega, params.inertia * omega)) / params.inertia
    return jnp.concatenate([vel, accel, quat_dot, omega_dot])


def hover_state(position: jax.Array) -> jax.Array:
    """Sim state ``[13]`` at ``position`` ([3]), at rest and level (q = (1, 0, 0, 0))."""
    return jnp.concatenate([f32(position), jnp.zeros(3), f32([1.0, 0, 0, 0]), jnp.zeros(3)])


class QuadrotorEnv:
    """Crazyflie helix tracking, MDP (``safe=False``) or CMDP (``safe=True``). See module doc."""

    obs_size = OBS_SIZE
    action_size = ACTION_SIZE
    max_steps = 2000  # thesis §5-1-8
    #: ``envs_jax.make`` refuses overrides outside these physical ranges
    #: (``(lo, hi, lo_open)``; every override must also be finite and of its shape).
    PARAM_LIMITS = {
        "mass": (0.0, None, True),
        "gravity": (0.0, None, False),
        "inertia": (0.0, None, True),
        "arm_length": (0.0, None, True),
        "min_thrust_ratio": (0.0, None, False),
        "max_thrust_ratio": (0.0, None, True),
        "kp": (0.0, None, False),
        "kd": (0.0, None, False),
        "kp_attitude": (0.0, None, False),
        "kd_attitude": (0.0, None, False),
        "quat_gain": (0.0, None, False),
        "dt": (0.0, None, True),
        "action_high": (0.0, None, False),
        "helix_time": (0.0, None, True),
        "tracking_limit": (0.0, None, True),
        "z_limit": (0.0, None, True),
        "safety_margin": (0.0, None, False),
        "safety_scale": (0.0, None, False),
    }
    observation_space = Box(
        low=np.full(OBS_SIZE, -np.inf, np.float32),
        high=np.full(OBS_SIZE, np.inf, np.float32),
        shape=(OBS_SIZE,),
    )
    action_space = Box(
        low=-np.ones(ACTION_SIZE, np.float32),
        high=np.ones(ACTION_SIZE, np.float32),
        shape=(ACTION_SIZE,),
    )

    def __init__(self, safe: bool):
        self.safe = bool(safe)
        self.name = "quadrotor-safe" if self.safe else "quadrotor-cost"

    def default_params(self) -> QuadrotorParams:
        return default_params()

    def reset(self, key: jax.Array, params: QuadrotorParams) -> EnvState:
        """Start at the reference's t = 0 point, at rest (deterministic; ``key`` unused)."""
        del key
        target = reference(f32(0.0), params)
        x = hover_state(target)
        info = {k: 0.0 for k in INFO_KEYS}
        info["z"] = x[2]
        return make_state(jnp.concatenate([x, target]), x, info=info)

    def step(self, key: jax.Array, state: EnvState, action: jax.Array, params) -> EnvState:
        """One 5 ms control step: PD controller, rotor limits, Euler update, signals."""
        del key
        action, bad = sanitize_action(check_action(action, ACTION_SIZE, self.name))
        offset = jnp.clip(action, -1.0, 1.0) * params.action_high + params.disturbance
        x = state.sim
        force, moment = pd_controller(x, x[0:3] + offset[0:3], x[3:6] + offset[3:6], params)
        x_next = x + params.dt * dynamics(x, force, moment, params)

        time = state.t.astype(jnp.float32) * params.dt
        target_now = reference(time, params)
        target_next = reference(time + params.dt, params)
        dist = jnp.linalg.norm(x_next[0:3] - target_now)
        err_pre = jnp.linalg.norm(x[0:3] - target_now)
        err_post = jnp.linalg.norm(x_next[0:3] - target_next)
        err = jnp.where(params.pre_step_termination > 0.5, err_pre, err_post)
        finite = jnp.all(jnp.isfinite(x_next))
        terminated = (err > params.tracking_limit) | bad | ~finite | ~jnp.isfinite(err)

        safety, violation = self._safety(x_next[2], params)
        reward = 1.0 - dist if self.safe else -dist
        info = {
            "violation": violation,
            "nan_action": bad,
            "tracking_error": err,
            "z": x_next[2],
        }
        return make_state(
            jnp.concatenate([x_next, target_next]),
            x_next,
            reward=reward,
            cost=dist,
            safety_cost=safety,
            terminated=terminated,
            t=state.t + 1,
            info=info,
        )

    def _safety(self, z: jax.Array, params: QuadrotorParams) -> tuple[jax.Array, jax.Array]:
        """Safety cost b and violation flag (eq. 5-16 on z, or the code's variant)."""
        if not self.safe:
            return f32(0.0), f32(0.0)
        thesis_b = params.safety_scale * jnp.maximum(z - params.safety_margin * params.z_limit, 0)
        code_b = jnp.where(z >= params.code_safety_z, params.safety_scale * jnp.abs(z), 0.0)
        use_code = params.code_safety_cost > 0.5
        b = jnp.where(use_code, code_b, thesis_b)
        violation = jnp.where(use_code, z >= params.code_safety_z, z > params.z_limit)
        return b, violation.astype(jnp.float32)

    def disturbance_direction(self, state: EnvState, action: jax.Array) -> jax.Array:
        """-sign(a) ([6]): the impulse opposes the action (notes §3, action-disturbed envs)."""
        del state
        return -jnp.sign(jnp.nan_to_num(jnp.asarray(action, jnp.float32)))


ENVS = {
    "quadrotor-cost": lambda: QuadrotorEnv(safe=False),
    "quadrotor-safe": lambda: QuadrotorEnv(safe=True),
}
