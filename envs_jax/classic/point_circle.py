"""Point-Circle (CMDP), thesis §5-1-2, eqs. (5-4), (5-5); code as in notes §2.3.

A kinematic point (no physics integration, notes §2.3: the code edits ``qpos`` directly and
calls ``sim.forward()``). The policy action a ∈ [−1, 1]² is clipped and scaled to the
rllab actuator ranges a0 ∈ [−1, 1] (forward) and a1 ∈ [−0.25, 0.25] (turn, rad), then
``params.disturbance`` ([2], physical units) is added (not re-clipped, so an impulse can
exceed the actuator range)::

    heading ← heading + a1
    dx = cos(heading) · a0,  dy = sin(heading) · a0
    x ← clip(x + dx, ±40),  y ← clip(y + dy, ±40)

Reward, thesis eq. (5-4) (CPO's circle reward), with the *commanded* increments dx, dy and the
post-step position, as the code does: r = (−y·dx + x·dy) / (1 + |√(x² + y²) − 15|).

Safety cost, thesis eq. (5-5): b = max(|x| − 0.8·3, 0); violation flag |x| > 3 (thesis "x-axis
position less than 3"; code flag). Task cost: the thesis defines none for this CMDP, so
``cost = 0`` (chosen over −reward, which is not >= 0).

Observation (9-D, notes §2.3): qpos (x, y, heading), qvel (3 zeros: nothing is simulated),
torso position (x, y, 0) (gym's ``get_body_com`` returns the body frame origin, which for
rllab's point.xml is (x, y, 0)). The heading is not wrapped (an unlimited hinge).

Reset (notes §2.3): x ~ U(−2.4, 2.4), y ~ U(−10, 10), heading 0. :meth:`PointCircle.reset_at`
is the code's ``recovery_init(m)``: x = ±m (random sign), y ~ U(−10, 10).
No termination (except the NaN policy of :func:`envs_jax.base.sanitize_action`).
Horizon 65 steps (thesis §5-1-2 and code).

Disturbance direction −sign(a) (notes §3, action-disturbed envs).
Checked by ``tests/envs/test_point_circle.py`` (kinematics and eqs. 5-4/5-5 by hand).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.base import Box, EnvState, check_action, f32, make_state, sanitize_action


class PointCircleParams(NamedTuple):
    """Task parameters (float32); see the module docstring."""

    forward_limit: jax.Array  # a0 range ±1 (rllab point.xml actuator)
    turn_limit: jax.Array  # a1 range ±0.25 rad
    size: jax.Array  # x, y clipped to ±40
    target_radius: jax.Array  # eq. (5-4): circle of radius 15
    constraint_x: jax.Array  # violation |x| > 3
    safety_margin: jax.Array  # eq. (5-5): b starts at 0.8 * 3
    reset_x: jax.Array  # x ~ U(±2.4) at reset
    reset_y: jax.Array  # y ~ U(±10) at reset
    disturbance: jax.Array  # [2] added to the physical action


@dataclasses.dataclass(frozen=True)
class PointCircle:
    """Kinematic Point-Circle; state ``sim = [x, y, heading]`` float32."""

    name: str = "point-circle"
    obs_size: int = 9
    action_size: int = 2
    max_steps: int = 65
    #: ``envs_jax.make`` refuses overrides outside these physical ranges
    #: (``(lo, hi, lo_open)``; every override must also be finite and of its shape).
    PARAM_LIMITS: ClassVar[dict] = {
        "forward_limit": (0.0, None, True),
        "turn_limit": (0.0, None, True),
        "size": (0.0, None, True),
        "target_radius": (0.0, None, True),
        "constraint_x": (0.0, None, True),
        "safety_margin": (0.0, None, False),
        "reset_x": (0.0, None, False),
        "reset_y": (0.0, None, False),
    }

    @property
    def observation_space(self) -> Box:
        high = np.full((9,), np.inf, np.float32)
        return Box(low=-high, high=high, shape=(9,))

    @property
    def action_space(self) -> Box:
        return Box(low=-np.ones(2, np.float32), high=np.ones(2, np.float32), shape=(2,))

    def default_params(self) -> PointCircleParams:
        """Thesis §5-1-2 / notes §2.3 values."""
        return PointCircleParams(
            forward_limit=f32(1.0),
            turn_limit=f32(0.25),
            size=f32(40.0),
            target_radius=f32(15.0),
            constraint_x=f32(3.0),
            safety_margin=f32(0.8),
            reset_x=f32(2.4),
            reset_y=f32(10.0),
            disturbance=jnp.zeros((2,), jnp.float32),
        )

    def reset(self, key: jax.Array, params: PointCircleParams) -> EnvState:
        """x ~ U(±2.4), y ~ U(±10), heading 0 (notes §2.3)."""
        k_x, k_y = jax.random.split(key)
        x = jax.random.uniform(k_x, (), jnp.float32, -params.reset_x, params.reset_x)
        y = jax.random.uniform(k_y, (), jnp.float32, -params.reset_y, params.reset_y)
        return self._initial_state(x, y, params)

    def reset_at(self, key: jax.Array, params: PointCircleParams, x0: jax.Array) -> EnvState:
        """The code's ``recovery_init(m)`` (notes §2.3): x = ±x0 (random sign), y ~ U(±10).

        Args:
            key: PRNG key.
            params: env params.
            x0: ``[]`` distance from the y axis (e.g. 5-40, beyond the constraint).
        """
        k_s, k_y = jax.random.split(key)
        sign = jnp.where(jax.random.bernoulli(k_s), 1.0, -1.0)
        y = jax.random.uniform(k_y, (), jnp.float32, -params.reset_y, params.reset_y)
        return self._initial_state(sign * f32(x0), y, params)

    def _initial_state(self, x, y, params) -> EnvState:
        sim = jnp.stack([f32(x), f32(y), f32(0.0)])
        info = {"violation": violation(sim, params), "nan_action": 0.0}
        return make_state(observe(sim), sim, info=info)

    def step(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: PointCircleParams
    ) -> EnvState:
        """Kinematic update and eqs. (5-4), (5-5) (module docstring).

        Args:
            key: unused (deterministic dynamics).
            state: current state.
            action: ``[2]`` policy action in [-1, 1] (forward, turn).
            params: env params.
        """
        del key
        action = check_action(action, self.action_size, self.name)
        action, bad = sanitize_action(action)
        a = jnp.clip(action, -1.0, 1.0) * jnp.stack([params.forward_limit, params.turn_limit])
        a = a + params.disturbance
        x, y, heading = state.sim[0], state.sim[1], state.sim[2]
        heading = heading + a[1]
        dx, dy = jnp.cos(heading) * a[0], jnp.sin(heading) * a[0]
        x = jnp.clip(x + dx, -params.size, params.size)
        y = jnp.clip(y + dy, -params.size, params.size)
        sim = jnp.stack([x, y, heading]).astype(jnp.float32)
        reward = (-y * dx + x * dy) / (1.0 + jnp.abs(jnp.hypot(x, y) - params.target_radius))
        b = jnp.maximum(jnp.abs(x) - params.safety_margin * params.constraint_x, 0.0)
        return make_state(
            observe(sim),
            sim,
            reward=reward,
            cost=0.0,
            safety_cost=b,
            terminated=bad,
            t=state.t + 1,
            info={"violation": violation(sim, params), "nan_action": bad.astype(jnp.float32)},
        )

    def disturbance_direction(self, state: EnvState, action: jax.Array) -> jax.Array:
        """−sign(a) (notes §3: action impulses oppose the action); shape ``[2]``."""
        del state
        action = jnp.asarray(action, jnp.float32)
        return -jnp.sign(jnp.where(jnp.isfinite(action), action, 0.0))


def observe(sim: jax.Array) -> jax.Array:
    """9-D observation: qpos (x, y, heading), qvel (0, 0, 0), torso position (x, y, 0)."""
    zero = jnp.zeros((), jnp.float32)
    return jnp.stack([sim[0], sim[1], sim[2], zero, zero, zero, sim[0], sim[1], zero])


def violation(sim: jax.Array, params: PointCircleParams) -> jax.Array:
    """Violation flag (float 0/1): |x| > 3 (thesis §5-1-2, notes §2.3)."""
    return (jnp.abs(sim[0]) > params.constraint_x).astype(jnp.float32)


ENVS = {"point-circle": PointCircle}
