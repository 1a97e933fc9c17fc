"""Adapters from an ``envs_jax`` env to ``gymnasium.Env`` and ``gymnasium.vector.VectorEnv``.

For peers that speak gymnasium (Stable-Baselines3, ``gymnasium.utils.env_checker``) and for
users who want to drive our envs from ordinary Python loops:

- :class:`GymnasiumEnv` wraps ONE env (including its ``TimeLimit``, so ``truncated`` comes
  from the env). ``reset``/``step`` are jitted once per instance; the PRNG key is drawn from
  gymnasium's ``np_random`` at every reset, so ``reset(seed=s)`` is deterministic and
  gymnasium's seeding rules hold. ``info`` carries ``cost``, ``safety_cost``, ``t`` and the
  env's own ``info`` keys as Python floats.
- :class:`GymnasiumVectorEnv` runs ``num_envs`` copies with ONE jitted ``vmap`` of the step
  and auto-resets in gymnasium 1.x's **SAME_STEP** mode (the same semantics as
  ``lyajax.rollout.env_step``): for an env whose episode ended, the returned observation is
  the new episode's first one, while ``reward``, ``terminated``, ``truncated`` and every
  ``info`` entry describe the step that ended it; ``info["final_obs"]`` (a dense
  ``[num_envs, obs]`` float32 array, valid where ``info["_final_obs"]``) holds the true last
  observation. (gymnasium's ``SyncVectorEnv`` reports the reset's info for such envs and an
  object array of final observations; ours keeps the step's costs next to its reward.)

Reward is the env's ``reward`` (for the MDP cost tasks the envs define reward = -cost).

**Registered ids.** Importing this module registers every env of :func:`envs_jax.names` with
gymnasium as ``lyajax/<name>-v0`` (:func:`env_id`), so ``gymnasium.make`` and
``gymnasium.make_vec`` (which builds a :class:`GymnasiumVectorEnv`) work by id; keyword
arguments are the env's overrides (``max_steps``, ``EnvParams`` fields) plus ``seed`` and
``render_mode``. Without importing it first: ``gymnasium.make("envs_jax.gymnasium:lyajax/
cartpole-cost-v0")``. The specs set no ``max_episode_steps``: the env's own ``TimeLimit``
truncates.

**Rendering** (``render_mode="rgb_array"``, every env; ``[H, W, 3]`` uint8 frames): an env's
own ``render`` if it has one (grey frames repeated into RGB), MJX tasks with MuJoCo's renderer
(:func:`envs_jax.mjx.render.render_rollout`, tracking camera), the classic envs with the
matplotlib drawings of :mod:`envs_jax.classic.render` (drawn from the episode's observations so
far).

**Copies.** Both adapters pickle and deep-copy (SubprocVecEnv-style tools, ``copy.deepcopy``):
the jitted functions and the drawing canvas are left out and rebuilt on unpickling; the env
state, its PRNG key, the params and gymnasium's ``np_random`` travel as host arrays, so a copy
continues exactly where the original was. The jitted functions are shared by adapters of equal
envs (same pickled env and copy count), so copies and repeated ``make`` calls compile once.
"""

from __future__ import annotations

import functools
import inspect
import pickle
from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from envs_jax.base import Box, Discrete

_SEED_HIGH = 2**31 - 1


def to_gymnasium_space(space: Any) -> gymnasium.Space:
    """Convert an ``envs_jax`` :class:`Box` (float32) or :class:`Discrete` to gymnasium's."""
    if isinstance(space, Box):
        low = np.broadcast_to(np.asarray(space.low, np.float32), space.shape)
        high = np.broadcast_to(np.asarray(space.high, np.float32), space.shape)
        return gymnasium.spaces.Box(low=low, high=high, shape=tuple(space.shape), dtype=np.float32)
    if isinstance(space, Discrete):
        return gymnasium.spaces.Discrete(int(space.n))
    raise ValueError(f"space must be an envs_jax Box or Discrete, got {type(space).__name__}")


NAMESPACE, VERSION = "lyajax", 0
RENDER_MODES = ["rgb_array"]


def env_id(name: str) -> str:
    """The gymnasium id of an ``envs_jax`` name: ``lyajax/<name>-v0``."""
    return f"{NAMESPACE}/{name}-v{VERSION}"


def register_envs() -> list[str]:
    """Register every ``envs_jax`` env with gymnasium (again: no-op); returns the ids."""
    from envs_jax.registry import names

    ids = []
    for name in names():
        gid = env_id(name)
        if gid not in gymnasium.registry:
            gymnasium.register(
                id=gid,
                entry_point="envs_jax.gymnasium:make_gymnasium",
                vector_entry_point="envs_jax.gymnasium:make_gymnasium",
                kwargs={"name": name},
            )
        ids.append(gid)
    return ids


def _render_fps(env: Any, params: Any) -> float:
    """Real-time frame rate: 1 / the env's step (MJX ``dt``, ``params.tau`` or ``params.dt``)."""
    sim = getattr(getattr(env, "unwrapped", env), "sim", None)
    dt = getattr(sim, "dt", None) if hasattr(sim, "mj_model") else None
    for field in ("tau", "dt"):
        if dt is None and hasattr(params, field):
            dt = getattr(params, field)
    dt = None if dt is None else float(np.asarray(dt))
    return round(1.0 / dt, 3) if dt else 30.0


def _qpos(sim: Any) -> np.ndarray:
    """The MuJoCo ``qpos`` in an MJX env's ``sim`` (``mjx.Data`` or a tuple starting with one)."""
    data = sim[0] if isinstance(sim, tuple) and sim else sim
    return np.asarray(data.qpos)


class _Copyable:
    """Pickling / deep copy without the jitted functions (rebuilt by ``_compile``)."""

    _NOT_COPIED = ("_reset_fn", "_step_fn", "_canvas")

    def __getstate__(self) -> dict:
        state = {k: v for k, v in self.__dict__.items() if k not in self._NOT_COPIED}
        for k in ("_state", "_states", "params"):
            if k in state:
                state[k] = jax.device_get(state[k])
        if state.get("_key") is not None:
            state["_key"] = np.asarray(jax.random.key_data(state["_key"]))
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self._key is not None:
            self._key = jax.random.wrap_key_data(jnp.asarray(self._key))
        self._compile()

    def _compile(self) -> None:
        self._reset_fn, self._step_fn = _jitted(type(self), self.env, getattr(self, "num_envs", 1))


#: Jitted (reset, step) per adapter class, env and copy count, shared by equal envs: copies
#: (pickle, deepcopy) and repeated ``gymnasium.make`` calls of one id compile once.
_JITTED: dict[tuple, tuple] = {}


def _jitted(cls: type, env: Any, num_envs: int) -> tuple:
    try:  # equal pickles = the same env (the classic envs are plain dataclasses)
        key: tuple = (cls, pickle.dumps(env), num_envs)
    except Exception:  # an env that does not pickle: shared only by the same object
        key = (cls, id(env), num_envs)
    if key not in _JITTED:
        reset = functools.partial(cls._reset_impl, env, num_envs)
        step = functools.partial(cls._step_impl, env, num_envs)
        _JITTED[key] = (jax.jit(reset), jax.jit(step), env)  # env kept: its id stays unique
    return _JITTED[key][:2]


def _host_info(state: Any) -> dict[str, Any]:
    """The step signals beyond reward, as one device->host transfer."""
    info = {"cost": state.cost, "safety_cost": state.safety_cost, "t": state.t}
    info.update(state.info)
    return info


class GymnasiumEnv(_Copyable, gymnasium.Env):
    """One ``envs_jax`` env as a ``gymnasium.Env``.

    Args:
        env: an env with the ``envs_jax`` protocol (e.g. from :func:`envs_jax.make`).
        params: its params.
        seed: seed used by the first ``reset()`` if that call passes none.
        render_mode: ``None`` or ``"rgb_array"`` (module docstring); anything else raises
            ``ValueError``.
    """

    def __init__(self, env: Any, params: Any, seed: int | None = None, render_mode=None):
        modes = list(RENDER_MODES)
        if render_mode is not None and render_mode not in modes:
            raise ValueError(
                f"render_mode must be None or one of {modes} for {getattr(env, 'name', env)}, "
                f"got {render_mode!r}"
            )
        self.metadata = {"render_modes": modes, "render_fps": _render_fps(env, params)}
        self.render_mode = render_mode
        self.env, self.params = env, params
        self.observation_space = to_gymnasium_space(env.observation_space)
        self.action_space = to_gymnasium_space(env.action_space)
        self._discrete = isinstance(self.action_space, gymnasium.spaces.Discrete)
        self._first_seed = seed
        self._state = None
        self._key = None
        self._frames_obs: list[np.ndarray] = []  # this episode's observations (rendering)
        self._compile()

    @staticmethod
    def _reset_impl(env: Any, num_envs: int, seed: jax.Array, params: Any):
        key, k_reset = jax.random.split(jax.random.key(seed))
        state = env.reset(k_reset, params)
        return key, state, (state.obs, _host_info(state))

    @staticmethod
    def _step_impl(env: Any, num_envs: int, key: jax.Array, state: Any, action, params: Any):
        key, k_step = jax.random.split(key)
        nxt = env.step(k_step, state, action, params)
        return key, nxt, (nxt.obs, nxt.reward, nxt.terminated, nxt.truncated, _host_info(nxt))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; returns ``(obs [obs_size] float32, info)``."""
        if seed is None and self._np_random is None:
            seed = self._first_seed
        super().reset(seed=seed)
        jax_seed = np.int32(self.np_random.integers(0, _SEED_HIGH))
        self._key, self._state, out = self._reset_fn(jax_seed, self.params)
        obs, info = jax.device_get(out)
        obs = np.array(obs, np.float32)
        if self.render_mode is not None:
            self._frames_obs = [obs]
        return obs, {k: float(v) for k, v in info.items()}

    def step(self, action):
        """Returns ``(obs, reward, terminated, truncated, info)`` as numpy / Python scalars."""
        if self._state is None:
            raise RuntimeError("GymnasiumEnv.step() called before reset()")
        action = np.asarray(action, np.int32 if self._discrete else np.float32)
        self._key, self._state, out = self._step_fn(self._key, self._state, action, self.params)
        obs, reward, terminated, truncated, info = jax.device_get(out)
        info = {k: float(v) for k, v in info.items()}
        obs = np.array(obs, np.float32)
        if self.render_mode is not None:
            self._frames_obs.append(obs)
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self):
        """``[H, W, 3]`` uint8 frame of the current state (``render_mode="rgb_array"``);
        ``None`` without a render mode or before the first ``reset``."""
        if self.render_mode is None or self._state is None:
            return None
        own = getattr(self.env, "render", None)
        if own is not None:  # the env draws itself, e.g. a pixel task's screen
            takes_params = len(inspect.signature(own).parameters) > 1
            frame = np.asarray(own(self._state, self.params) if takes_params else own(self._state))
            return np.repeat(frame[..., None], 3, axis=-1) if frame.ndim == 2 else frame
        if hasattr(getattr(self.env.unwrapped, "sim", None), "mj_model"):  # an MJX task
            from envs_jax.mjx.render import render_rollout

            qpos = _qpos(jax.device_get(self._state.sim))
            return render_rollout(self.env, qpos[None], camera="track")[0]
        if getattr(self, "_canvas", None) is None:
            from envs_jax.classic.render import Canvas

            self._canvas = Canvas(str(getattr(self.env, "name", "")))
        return self._canvas.frame(np.stack(self._frames_obs), len(self._frames_obs) - 1)


class GymnasiumVectorEnv(_Copyable, gymnasium.vector.VectorEnv):
    """``num_envs`` copies of one ``envs_jax`` env, vmapped and jitted, SAME_STEP auto-reset.

    Args:
        env: an env with the ``envs_jax`` protocol (e.g. from :func:`envs_jax.make`).
        params: its params (shared by all copies).
        num_envs: number of parallel envs (>= 1).
        seed: seed used by the first ``reset()`` if that call passes none.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, env: Any, params: Any, num_envs: int, seed: int | None = None):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.env, self.params = env, params
        self.num_envs = int(num_envs)
        self.single_observation_space = to_gymnasium_space(env.observation_space)
        self.single_action_space = to_gymnasium_space(env.action_space)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._discrete = isinstance(self.single_action_space, gymnasium.spaces.Discrete)
        self._first_seed = seed
        self._states = None
        self._key = None
        self._compile()

    @staticmethod
    def _reset_impl(env: Any, num_envs: int, seed: jax.Array, params: Any):
        key, k_reset = jax.random.split(jax.random.key(seed))
        keys = jax.random.split(k_reset, num_envs)
        states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
        return key, states, (states.obs, _host_info(states))

    @staticmethod
    def _step_impl(env: Any, num_envs: int, key: jax.Array, states: Any, actions, params: Any):
        key, k_step, k_reset = jax.random.split(key, 3)
        n = num_envs
        step = jax.vmap(env.step, in_axes=(0, 0, 0, None))
        nxt = step(jax.random.split(k_step, n), states, actions, params)
        fresh = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, n), params)
        done = nxt.terminated | nxt.truncated

        def pick(a, b):
            return jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)

        carried = jax.tree.map(pick, fresh, nxt)
        out = (carried.obs, nxt.reward, nxt.terminated, nxt.truncated, nxt.obs, _host_info(nxt))
        return key, carried, out

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset all copies; returns ``(obs [num_envs, obs_size], info of [num_envs] arrays)``."""
        if seed is None and self._np_random is None:
            seed = self._first_seed
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError(f"seed must be an int or None, got {type(seed).__name__}")
        super().reset(seed=seed)
        jax_seed = np.int32(self.np_random.integers(0, _SEED_HIGH))
        self._key, self._states, out = self._reset_fn(jax_seed, self.params)
        obs, info = jax.device_get(out)
        return np.array(obs, np.float32), self._batched_info(info)

    def step(self, actions):
        """Step all copies; SAME_STEP auto-reset (see the module docstring)."""
        if self._states is None:
            raise RuntimeError("GymnasiumVectorEnv.step() called before reset()")
        actions = np.asarray(actions, np.int32 if self._discrete else np.float32)
        self._key, self._states, out = self._step_fn(self._key, self._states, actions, self.params)
        obs, reward, terminated, truncated, final_obs, info = jax.device_get(out)
        info = self._batched_info(info)
        done = np.logical_or(terminated, truncated)
        info["final_obs"] = np.array(final_obs, np.float32)
        info["_final_obs"] = done
        return (
            np.array(obs, np.float32),
            np.array(reward, np.float32),
            np.array(terminated, np.bool_),
            np.array(truncated, np.bool_),
            info,
        )

    def _batched_info(self, info: dict) -> dict:
        out = {}
        for k, v in info.items():
            out[k] = np.array(v)
            out[f"_{k}"] = np.ones(self.num_envs, np.bool_)
        return out


def make_gymnasium(
    name: str,
    *,
    num_envs: int | None = None,
    seed: int | None = None,
    render_mode: str | None = None,
    **overrides: Any,
):
    """``envs_jax.make(name, **overrides)`` wrapped as a gymnasium env.

    Returns a :class:`GymnasiumEnv`, or a :class:`GymnasiumVectorEnv` if ``num_envs`` is given.
    The entry point of the registered ids (``gymnasium.make`` / ``make_vec``).
    """
    from envs_jax.registry import make

    env, params = make(name, **overrides)
    if num_envs is not None:
        if render_mode is not None:
            raise ValueError("render_mode is not supported by GymnasiumVectorEnv; use None")
        return GymnasiumVectorEnv(env, params, num_envs, seed=seed)
    return GymnasiumEnv(env, params, seed=seed, render_mode=render_mode)


register_envs()
