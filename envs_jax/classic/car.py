"""2-D Car with range sensors (MDP), thesis §5-1-7, eqs. (5-12), (5-13); code as notes §2.8.

World (notes §2.8, the MorvanZhou car env the thesis adapts): a 500×500 px box with a square
obstacle with corners (120, 120)-(380, 380). The car starts at (450, 300) with heading −π/2
and moves at constant speed 50 px/s with dt = 0.1 s, i.e. 5 px per step. The policy action
a ∈ [−1, 1] is clipped; ``params.disturbance`` ([1]) is added to it (not re-clipped) and::

    heading ← heading + (a + d) · π/30
    (x, y)  ← (x, y) + speed · dt · (cos heading, sin heading)

Sensors: 5 rays at angles linspace(−π/2, π/2, 5) relative to the heading, range 150 px.
Each reading is the exact distance to the nearest intersection of the ray segment with the
4 world walls and the 4 obstacle edges (vectorised segment/segment intersection, same test
as the code), or 150 if none. Observation = readings / 150, shape [5] (the code's
``_get_state``; the thesis also names the intersection points in s_t = [d, end_x, end_y], but
the code observes only the distances, and so do we: nothing is appended).

Collision: any reading < 20 px (half the car length 40, notes §2.8) terminates the episode
with cost 1000 (eq. 5-12). Otherwise cost = |a| (eq. 5-13 prints c = a; a cost must be
>= 0 and the code uses |a|, so we use |a| of the clipped policy action). reward = −cost,
safety cost 0 (MDP). ``info["violation"]`` = the collision flag (the code's flag is always 0).

Horizon: 600 steps (thesis §5-1-7; the code used 50: ``make("car", max_steps=50)``).
Reset is deterministic (code). Disturbance direction −sign(a) (notes §3).
Checked by ``tests/envs/test_car.py`` (sensor readings against analytic distances).
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.base import Box, EnvState, check_action, f32, make_state, sanitize_action

NUM_SENSORS = 5


class CarParams(NamedTuple):
    """World and task parameters (float32); see the module docstring."""

    world_size: jax.Array  # px, the world is [0, world_size]²
    obstacle_low: jax.Array  # px, obstacle lower-left corner (both coordinates)
    obstacle_high: jax.Array  # px, obstacle upper-right corner
    start_x: jax.Array  # px
    start_y: jax.Array  # px
    start_heading: jax.Array  # rad
    speed: jax.Array  # px/s
    dt: jax.Array  # s
    turn_rate: jax.Array  # rad per unit action (π/30)
    sensor_max: jax.Array  # px, sensor range
    collision_distance: jax.Array  # px, terminate when a reading is below this
    collision_cost: jax.Array  # eq. (5-12)
    disturbance: jax.Array  # [1] added to the (clipped) action


@dataclasses.dataclass(frozen=True)
class Car:
    """Range-sensor car; state ``sim = [x, y, heading]`` float32 (px, px, rad)."""

    name: str = "car"
    obs_size: int = NUM_SENSORS
    action_size: int = 1
    max_steps: int = 600
    #: ``envs_jax.make`` refuses overrides outside these physical ranges
    #: (``(lo, hi, lo_open)``; every override must also be finite and of its shape).
    PARAM_LIMITS: ClassVar[dict] = {
        "world_size": (0.0, None, True),
        "speed": (0.0, None, False),
        "dt": (0.0, None, True),
        "sensor_max": (0.0, None, True),
        "collision_distance": (0.0, None, False),
        "collision_cost": (0.0, None, False),
    }

    @property
    def observation_space(self) -> Box:
        return Box(
            low=np.zeros(NUM_SENSORS, np.float32),
            high=np.ones(NUM_SENSORS, np.float32),
            shape=(NUM_SENSORS,),
        )

    @property
    def action_space(self) -> Box:
        return Box(low=-np.ones(1, np.float32), high=np.ones(1, np.float32), shape=(1,))

    def default_params(self) -> CarParams:
        """Code values (notes §2.8), thesis §5-1-7 costs."""
        return CarParams(
            world_size=f32(500.0),
            obstacle_low=f32(120.0),
            obstacle_high=f32(380.0),
            start_x=f32(450.0),
            start_y=f32(300.0),
            start_heading=f32(-math.pi / 2),
            speed=f32(50.0),
            dt=f32(0.1),
            turn_rate=f32(math.pi / 30),
            sensor_max=f32(150.0),
            collision_distance=f32(20.0),
            collision_cost=f32(1000.0),
            disturbance=jnp.zeros((1,), jnp.float32),
        )

    def reset(self, key: jax.Array, params: CarParams) -> EnvState:
        """Deterministic start (450, 300), heading −π/2 (code); ``key`` is unused."""
        del key
        sim = jnp.stack([params.start_x, params.start_y, params.start_heading])
        readings = sensor_readings(sim, params)
        info = {"violation": 0.0, "nan_action": 0.0}
        return make_state(readings / params.sensor_max, sim, info=info)

    def step(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: CarParams
    ) -> EnvState:
        """Turn, move 5 px, read the sensors, check collision (module docstring).

        Args:
            key: unused (deterministic dynamics).
            state: current state.
            action: ``[1]`` steering in [-1, 1].
            params: env params.
        """
        del key
        action = check_action(action, self.action_size, self.name)
        action, bad = sanitize_action(action)
        a = jnp.clip(action[0], -1.0, 1.0)
        heading = state.sim[2] + (a + params.disturbance[0]) * params.turn_rate
        step_len = params.speed * params.dt
        x = state.sim[0] + step_len * jnp.cos(heading)
        y = state.sim[1] + step_len * jnp.sin(heading)
        sim = jnp.stack([x, y, heading]).astype(jnp.float32)
        readings = sensor_readings(sim, params)
        collided = jnp.min(readings) < params.collision_distance
        cost = jnp.where(collided, params.collision_cost, jnp.abs(a))
        return make_state(
            readings / params.sensor_max,
            sim,
            reward=-cost,
            cost=cost,
            safety_cost=0.0,
            terminated=collided | bad,
            t=state.t + 1,
            info={"violation": collided, "nan_action": bad},
        )

    def disturbance_direction(self, state: EnvState, action: jax.Array) -> jax.Array:
        """−sign(a) (notes §3: action impulses oppose the action); shape ``[1]``."""
        del state
        action = jnp.asarray(action, jnp.float32)
        return -jnp.sign(jnp.where(jnp.isfinite(action), action, 0.0))


def segments(params: CarParams) -> tuple[jax.Array, jax.Array]:
    """The 4 world walls and 4 obstacle edges as ``(start [8, 2], direction [8, 2])``."""
    w, lo, hi = params.world_size, params.obstacle_low, params.obstacle_high
    zero = jnp.zeros((), jnp.float32)

    def box(a, b):
        corners = jnp.stack(
            [jnp.stack([a, a]), jnp.stack([b, a]), jnp.stack([b, b]), jnp.stack([a, b])]
        )
        return corners, jnp.roll(corners, -1, axis=0) - corners

    wall_p, wall_r = box(zero, w)
    obs_p, obs_r = box(lo, hi)
    return jnp.concatenate([wall_p, obs_p]), jnp.concatenate([wall_r, obs_r])


def sensor_readings(sim: jax.Array, params: CarParams) -> jax.Array:
    """Exact ray/segment distances for the 5 sensors (module docstring).

    Args:
        sim: ``[3]`` car state ``[x, y, heading]``.
        params: env params.

    Returns:
        ``[5]`` distances in px, at most ``sensor_max``, sensors ordered from heading − π/2
        (right of the car) to heading + π/2.
    """
    angles = sim[2] + jnp.linspace(-jnp.pi / 2, jnp.pi / 2, NUM_SENSORS, dtype=jnp.float32)
    s = params.sensor_max * jnp.stack([jnp.cos(angles), jnp.sin(angles)], axis=-1)  # [5, 2]
    p, r = segments(params)  # [8, 2]
    q = sim[:2]

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    qp = (q - p)[None, :, :]  # [1, 8, 2]
    denom = cross(r[None], s[:, None])  # [5, 8]
    ok = denom != 0
    safe = jnp.where(ok, denom, 1.0)
    t = cross(qp, s[:, None]) / safe  # position along the segment
    u = cross(qp, r[None]) / safe  # position along the ray
    hit = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    dist = jnp.where(hit, u * params.sensor_max, params.sensor_max)
    return jnp.min(dist, axis=1).astype(jnp.float32)


ENVS = {"car": Car}
