"""HalfCheetah on MJX: ``halfcheetah-safe`` (thesis §5-1-4) and ``halfcheetah-cost`` (LAC paper).

Model: gymnasium's own ``gymnasium/envs/mujoco/assets/half_cheetah.xml``, loaded from the
installed package at run time; frame_skip 5, timestep 0.01 s, so an env step is
dt = 0.05 s (notes §2.5; gymnasium HalfCheetah-v5 defaults).

Observation (17-D): gymnasium HalfCheetah-v5 with
``exclude_current_positions_from_observation=True``: ``qpos[1:] ++ qvel`` (notes §2.5).
Action: ``[-1, 1]^6`` mapped to the actuator ``ctrlrange`` (which is ``[-1, 1]``), plus
``params.disturbance`` and Gaussian ``params.action_noise`` (notes §2.10
``process_noise``; std 0 by default). MuJoCo clamps the control to ``ctrlrange``; the
control cost is computed on the action the env received (policy action + disturbance +
noise), as the original code does when it adds disturbances to the action (notes §3).
Reset: gymnasium v5 / notes §2.4: ``qpos = init_qpos + U(-0.1, 0.1)``,
``qvel = init_qvel + 0.1 N(0, 1)`` (scale ``params.reset_noise``).

Forward velocity ``v = (qpos[0]' - qpos[0]) / dt`` (m/s), exactly as gymnasium v5 computes
it (the thesis says "speed of the centre of mass"; gymnasium and the original code use the
root x slide joint, and so do we).

``halfcheetah-safe`` (CMDP, thesis eq. 5-8, 5-9; 200 steps; no termination):
    reward      r = v - 0.1 ||a||^2                      (eq. 5-8)
    cost        c = 0 (the thesis gives no task cost for this CMDP; -r is not >= 0, as
                for point-circle)
    safety cost b = max(|v| - 0.9 * 3, 0)^2              (eq. 5-9)
    violation   |v| > 3 (notes §2.5)

``halfcheetah-cost`` (MDP, LAC paper, notes §2.10; 200 steps):
    cost        c = (v - 1)^2 (velocity tracking at 1 m/s; the original computes a
                control cost but does not add it)
    reward      r = -c;  safety cost b = 0;  violation 0
    terminated  |obs[2]| > pi/2 (back-thigh angle, notes §2.10; not in the paper text)

Physics failure (``envs_jax.mjx.base``): a step whose velocities leave the model's bound
(314 rad/s per hinge, rooty included; 800 m/s for the rootx / rootz slides) in any substep,
or become non-finite, is discarded (the previous state kept, so v = 0), ends the episode as
truncated, and sets ``info["diverged"]`` (``info["nan_state"]`` too if non-finite).

Solver: ``solver="xml"`` (default, = CPU MuJoCo: Newton, 100 iterations, 50 line-search
steps) or ``"fast"`` (Newton, 2 iterations, 4 line-search steps; names ``*-fast``).
Checked by ``tests/envs/mjx/test_mjx_halfcheetah.py`` (MJX vs ``mujoco.mj_step``, and reward /
safety cost vs gymnasium's own HalfCheetah-v5).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from envs_jax.base import Box, EnvState, f32, make_state
from envs_jax.mjx.base import guard_physics
from envs_jax.mjx.locomotion import Locomotion, cost_task, safe_task


class HalfCheetahParams(NamedTuple):
    """Parameters (float32 arrays; vmappable).

    Attributes:
        disturbance: ``[6]`` added to the physical action (notes §3).
        action_noise: ``[]`` std of Gaussian noise added to the action (notes §2.10).
        reset_noise: ``[]`` reset noise scale (gymnasium v5 ``reset_noise_scale`` = 0.1).
        ctrl_cost_weight: ``[]`` 0.1 (eq. 5-8).
        speed_limit: ``[]`` 0.9 * 3 = 2.7 m/s (eq. 5-9).
        violation_speed: ``[]`` 3 m/s (notes §2.5).
        target_speed: ``[]`` 1 m/s (``halfcheetah-cost``, notes §2.10).
        max_thigh_angle: ``[]`` pi/2 rad (``halfcheetah-cost`` termination, notes §2.10).
    """

    disturbance: jax.Array
    action_noise: jax.Array
    reset_noise: jax.Array
    ctrl_cost_weight: jax.Array
    speed_limit: jax.Array
    violation_speed: jax.Array
    target_speed: jax.Array
    max_thigh_angle: jax.Array


class HalfCheetah(Locomotion):
    """MJX HalfCheetah with the thesis's safety cost or the LAC paper's tracking cost.

    Args:
        task: ``"safe"`` (thesis §5-1-4) or ``"cost"`` (LAC paper, notes §2.10).
        solver: ``"xml"`` (CPU-MuJoCo settings) or ``"fast"`` (see module docstring).
    """

    costly_reset = True  # reset = a physics forward pass (lyajax.rollout.reset_per_step)

    frame_skip = 5
    max_steps = 200

    def __init__(self, task: str = "safe", solver: str = "xml"):
        super().__init__("halfcheetah", "half_cheetah.xml", task, solver)
        self.obs_size = self.nq - 1 + self.nv
        self.observation_space = Box(-jnp.inf, jnp.inf, (self.obs_size,))

    def default_params(self) -> HalfCheetahParams:
        return HalfCheetahParams(
            ctrl_cost_weight=f32(0.1), max_thigh_angle=f32(jnp.pi / 2), **self._shared_params()
        )

    def _obs(self, data) -> jax.Array:
        return jnp.concatenate([data.qpos[1:], data.qvel])

    def reset(self, key: jax.Array, params: HalfCheetahParams) -> EnvState:
        data = self._reset_data(key, params)
        return make_state(self._obs(data), data, info=self._info(0.0, False, False, False, False))

    def step(self, key, state: EnvState, action, params: HalfCheetahParams) -> EnvState:
        ctrl, nan_action = self._control(key, action, params)
        prev = state.sim
        data, nan_state, diverged = guard_physics(prev, *self.sim.checked_physics(prev, ctrl))
        v = (data.qpos[0] - prev.qpos[0]) / f32(self.sim.dt)
        obs = self._obs(data)
        if self.task == "safe":
            reward = v - params.ctrl_cost_weight * jnp.sum(jnp.square(ctrl))
            signals = safe_task(v, params, reward, terminated=nan_action)
        else:
            thigh = jnp.abs(obs[2]) > params.max_thigh_angle
            signals = cost_task(v, params, terminated=thigh | nan_action)
        return self._next_state(state, obs, data, v, signals, nan_action, nan_state, diverged)
