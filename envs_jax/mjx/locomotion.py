"""What the MJX locomotion envs (HalfCheetah, Ant) share: the reset noise, the action path,
the info dict and their two tasks on the forward velocity ``v``:

- ``safe`` (CMDP): the env's reward, cost 0, safety cost ``max(|v| - speed_limit, 0)^2``,
  violation ``|v| > violation_speed`` (thesis eqs. 5-7, 5-9);
- ``cost`` (MDP): cost ``(v - target_speed)^2``, reward ``-cost``, safety cost 0, no
  violation (the LAC paper's tracking cost).

The termination is each env's own (module docstrings of ``half_cheetah.py`` and ``ant.py``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from envs_jax.base import Box, EnvState, check_action, f32, make_state, sanitize_action
from envs_jax.mjx.base import MjxTask, control_from_action, guard_signals, package_asset


class Signals(NamedTuple):
    """One step's task signals."""

    reward: jax.Array
    cost: jax.Array
    safety_cost: jax.Array
    violation: jax.Array
    terminated: jax.Array


def safe_task(v: jax.Array, params: Any, reward: jax.Array, terminated: jax.Array) -> Signals:
    """The speed-limited CMDP: the env's ``reward`` and ``terminated``, the speed's safety cost."""
    safety = jnp.square(jnp.maximum(jnp.abs(v) - params.speed_limit, 0.0))
    return Signals(reward, f32(0.0), safety, jnp.abs(v) > params.violation_speed, terminated)


def cost_task(v: jax.Array, params: Any, terminated: jax.Array) -> Signals:
    """The target-speed MDP: cost ``(v - target_speed)^2``, reward ``-cost``."""
    cost = jnp.square(v - params.target_speed)
    return Signals(-cost, cost, f32(0.0), jnp.asarray(False), terminated)


class Locomotion:
    """Base of the MJX locomotion envs (a subclass sets ``frame_skip``, its observation and
    its ``step``).

    Args:
        prefix: the env name's start: ``<prefix>-<task>``, ``-<solver>`` unless ``"xml"``.
        asset: the model, a file of gymnasium's ``envs/mujoco/assets/``.
        task: ``"safe"`` or ``"cost"`` (module docstring).
        solver: ``"xml"`` or ``"fast"`` (``envs_jax.mjx.base.SOLVERS``).
    """

    def __init__(self, prefix: str, asset: str, task: str, solver: str):
        if task not in ("safe", "cost"):
            raise ValueError(f"{type(self).__name__}: task must be 'safe' or 'cost', got {task!r}")
        self.task = task
        self.name = f"{prefix}-{task}" + ("" if solver == "xml" else f"-{solver}")
        xml = package_asset("gymnasium", "gymnasium[mujoco]", f"envs/mujoco/assets/{asset}")
        self.sim = MjxTask(xml, self.frame_skip, solver)
        m = self.sim.mj_model
        self.init_qpos = jnp.asarray(m.qpos0, jnp.float32)
        self.nq, self.nv = int(m.nq), int(m.nv)
        self.action_size = int(m.nu)
        self.action_space = Box(-1.0, 1.0, (self.action_size,))

    @staticmethod
    def _info(v, violation, nan_action, nan_state, diverged=False) -> dict:
        return {
            "x_velocity": v,
            "violation": violation,
            "nan_action": nan_action,
            "nan_state": nan_state,
            "diverged": diverged,
        }

    def _shared_params(self) -> dict:
        """Default values of the parameters every locomotion env has: no disturbance or
        action noise, reset noise 0.1, speed limit 0.9 * 3 m/s, violation above 3 m/s, target
        speed 1 m/s."""
        return {
            "disturbance": jnp.zeros(self.action_size, jnp.float32),
            "action_noise": f32(0.0),
            "reset_noise": f32(0.1),
            "speed_limit": f32(0.9 * 3.0),
            "violation_speed": f32(3.0),
            "target_speed": f32(1.0),
        }

    def _reset_data(self, key: jax.Array, params: Any) -> Any:
        """``qpos0 + U(-s, s)``, ``s N(0, 1)`` velocities, ``s = params.reset_noise``."""
        kq, kv = jax.random.split(key)
        s = params.reset_noise
        qpos = self.init_qpos + jax.random.uniform(kq, (self.nq,), jnp.float32, -s, s)
        qvel = s * jax.random.normal(kv, (self.nv,), jnp.float32)
        return self.sim.init_data(qpos, qvel)

    def physical_action(self, key, action, params) -> jax.Array:
        """Policy action in [-1, 1] -> the control the env receives (before MuJoCo's clamp)."""
        return control_from_action(key, self.sim, action, params)

    def _control(self, key, action, params) -> tuple[jax.Array, jax.Array]:
        """``(control, nan_action)`` of a policy action (checked; a NaN action is zeroed)."""
        action = check_action(action, self.action_size, self.name)
        action, nan_action = sanitize_action(action)
        return self.physical_action(key, action, params), nan_action

    def _next_state(
        self, state: EnvState, obs, data, v, signals: Signals, nan_action, nan_state, diverged
    ) -> EnvState:
        """The step's state; a diverged step truncates the episode, non-finite signals are
        zeroed (``guard_signals``)."""
        reward, cost, safety, diverged = guard_signals(
            signals.reward, signals.cost, signals.safety_cost, diverged
        )
        terminated = signals.terminated
        return make_state(
            obs,
            data,
            reward=reward,
            cost=cost,
            safety_cost=safety,
            terminated=terminated,
            truncated=diverged & ~terminated,
            t=state.t + 1,
            info=self._info(v, signals.violation, nan_action, nan_state, diverged),
        )

    def disturbance_direction(self, state: EnvState, action: jax.Array) -> jax.Array:
        """-sign(a): the LAC paper's action impulse direction (notes §3)."""
        return -jnp.sign(jnp.asarray(action, jnp.float32))
