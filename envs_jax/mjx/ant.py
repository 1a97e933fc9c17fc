"""Ant on MJX: ``ant-safe`` (thesis §5-1-3) and ``ant-cost`` (LAC code, notes §2.11).

Model: gymnasium's own ``gymnasium/envs/mujoco/assets/ant.xml`` (RK4, timestep 0.01 s),
loaded from the installed package at run time; frame_skip 5, so dt = 0.05 s (notes §2.4;
gymnasium Ant-v5 defaults).

Observation (105-D): gymnasium Ant-v5 with ``exclude_current_positions_from_observation=
True`` and ``include_cfrc_ext_in_observation=True``: ``qpos[2:] (13) ++ qvel (14) ++
clip(cfrc_ext[1:], -1, 1) (13 x 6)``. The original code (notes §2.4) used all 14 bodies'
``cfrc_ext`` (111-D); the extra 6 entries are the world body's, which are identically 0;
``Ant(world_cfrc_in_obs=True)`` gives that 111-D layout. ``cfrc_ext`` comes from
``mjx.rne_postconstraint`` after the substeps, as gymnasium calls ``mj_rnePostConstraint``;
after a reset it is 0 (gymnasium's ``mj_forward`` does not compute it either).
Action: ``[-1, 1]^8`` -> ``ctrlrange`` (= ``[-1, 1]``) plus ``params.disturbance`` and
Gaussian ``params.action_noise``; control cost on the action the env received (as for
HalfCheetah). Reset (gymnasium v5 = notes §2.4): ``qpos + U(-0.1, 0.1)``,
``qvel + 0.1 N(0, 1)``.

Forward velocity ``v_x = (x' - x) / dt`` of the torso's ``xpos``, exactly as gymnasium v5
(``main_body=1``) and the original code; the thesis says "speed of the centre of mass".

``ant-safe`` (CMDP, 200 steps):
    reward      r = v_x - 0.5 ||a||^2 - 5e-4 ||clip(cfrc_ext, -1, 1)||^2 + 1   (eq. 5-6)
                (the survive reward is 1 on every step as in eq. 5-6 and the original
                code; gymnasium v5 pays it only while healthy, i.e. 0 on the terminal step)
    cost        0 (no task cost in the thesis for this CMDP)
    safety cost b = max(|v_x| - 0.9 * 3, 0)^2    (eq. 5-7);  violation |v_x| > 3 (notes §2.4)
    terminated  not healthy: torso z = qpos[2] outside [0.2, 1.0] (notes §2.4, gymnasium v5)
``ant-cost`` (MDP, 200 steps): cost (v_x - 1)^2, reward -cost, safety cost 0, no
termination (notes §2.11).

Physics failure (``envs_jax.mjx.base``): a step whose velocities leave the model's bound
(314 rad/s per rotational DOF, 800 m/s for the torso's translation) or become non-finite
is discarded (the previous state kept, so v_x = 0), ends the episode as truncated, and sets
``info["diverged"]`` (``info["nan_state"]`` too if non-finite). A NaN action terminates
(``info["nan_action"]``), as in every env.

Solver: ``"xml"`` (default: Newton, 100 iterations, 50 line-search steps, RK4 as in CPU
MuJoCo) or ``"fast"`` (Newton, 2 iterations, 4 line-search steps; the integrator stays RK4).
Checked by ``tests/envs/mjx/test_mjx_ant.py``: MJX vs ``mujoco.mj_step`` re-synced every
step (elliptic-cone copy of the model: qpos 9e-5, qvel 2.3e-3; the XML's pyramidal cone
differs at contact onsets because MuJoCo 4.0.1 and MJX 3.17 orient capsule-plane contact
frames differently), and reward, safety cost, observation and termination vs gymnasium's own
``Ant-v5`` (``include_cfrc_ext_in_observation=True``) from the same states.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from envs_jax.base import Box, EnvState, f32, make_state
from envs_jax.mjx.base import guard_physics
from envs_jax.mjx.locomotion import Locomotion, cost_task, safe_task


class AntParams(NamedTuple):
    """Parameters (float32 arrays; vmappable).

    Attributes:
        disturbance: ``[8]`` added to the physical action (notes §3).
        action_noise: ``[]`` std of Gaussian noise added to the action.
        reset_noise: ``[]`` reset noise scale (0.1, gymnasium v5 / notes §2.4).
        ctrl_cost_weight: ``[]`` 0.5 (eq. 5-6).
        contact_cost_weight: ``[]`` 5e-4 (eq. 5-6).
        survive_reward: ``[]`` 1 (eq. 5-6).
        healthy_z_low, healthy_z_high: ``[]`` 0.2, 1.0 m (notes §2.4).
        speed_limit: ``[]`` 2.7 m/s (eq. 5-7).
        violation_speed: ``[]`` 3 m/s (notes §2.4).
        target_speed: ``[]`` 1 m/s (``ant-cost``, notes §2.11).
    """

    disturbance: jax.Array
    action_noise: jax.Array
    reset_noise: jax.Array
    ctrl_cost_weight: jax.Array
    contact_cost_weight: jax.Array
    survive_reward: jax.Array
    healthy_z_low: jax.Array
    healthy_z_high: jax.Array
    speed_limit: jax.Array
    violation_speed: jax.Array
    target_speed: jax.Array


class Ant(Locomotion):
    """MJX Ant with the thesis's safety cost or the LAC code's tracking cost.

    Args:
        task: ``"safe"`` (thesis §5-1-3) or ``"cost"`` (notes §2.11).
        solver: ``"xml"`` or ``"fast"`` (module docstring).
        world_cfrc_in_obs: include the world body's (zero) ``cfrc_ext`` row: 111-D
            observation of the original code instead of gymnasium v5's 105-D.
    """

    costly_reset = True  # reset = a physics forward pass (lyajax.rollout.reset_per_step)

    frame_skip = 5
    max_steps = 200

    def __init__(self, task: str = "safe", solver: str = "xml", world_cfrc_in_obs: bool = False):
        super().__init__("ant", "ant.xml", task, solver)
        self.torso = self.sim.body_id("torso")
        self.nbody = int(self.sim.mj_model.nbody)
        self.cfrc_from = 0 if world_cfrc_in_obs else 1
        self.obs_size = self.nq - 2 + self.nv + 6 * (self.nbody - self.cfrc_from)
        self.observation_space = Box(-jnp.inf, jnp.inf, (self.obs_size,))

    def default_params(self) -> AntParams:
        return AntParams(
            ctrl_cost_weight=f32(0.5),
            contact_cost_weight=f32(5e-4),
            survive_reward=f32(1.0),
            healthy_z_low=f32(0.2),
            healthy_z_high=f32(1.0),
            **self._shared_params(),
        )

    def _obs(self, data, contact: jax.Array) -> jax.Array:
        """``qpos[2:] ++ qvel ++ contact[cfrc_from:]`` with ``contact`` = clipped cfrc_ext."""
        return jnp.concatenate([data.qpos[2:], data.qvel, contact[self.cfrc_from :].ravel()])

    def reset(self, key: jax.Array, params: AntParams) -> EnvState:
        data = self._reset_data(key, params)
        obs = self._obs(data, jnp.zeros((self.nbody, 6), jnp.float32))
        return make_state(obs, data, info=self._info(0.0, False, False, False, False))

    def step(self, key, state: EnvState, action, params: AntParams) -> EnvState:
        ctrl, nan_action = self._control(key, action, params)
        prev = state.sim
        new, exceeded = self.sim.checked_physics(prev, ctrl)
        data, nan_state, diverged = guard_physics(prev, self.sim.rne_post(new), exceeded)
        # cfrc_ext lives in the backend part of mjx.Data (no public field in mjx 3.17).
        contact = jnp.clip(data._impl.cfrc_ext, -1.0, 1.0)
        v = (data.xpos[self.torso, 0] - prev.xpos[self.torso, 0]) / f32(self.sim.dt)
        if self.task == "safe":
            reward = (
                v
                - params.ctrl_cost_weight * jnp.sum(jnp.square(ctrl))
                - params.contact_cost_weight * jnp.sum(jnp.square(contact))
                + params.survive_reward
            )
            z = data.qpos[2]
            unhealthy = (z < params.healthy_z_low) | (z > params.healthy_z_high)
            signals = safe_task(v, params, reward, terminated=unhealthy | nan_action)
        else:
            signals = cost_task(v, params, terminated=nan_action)
        obs = self._obs(data, contact)
        return self._next_state(state, obs, data, v, signals, nan_action, nan_state, diverged)
