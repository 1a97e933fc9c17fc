"""Pong and Pong-Safe on pixels (thesis §5-1-5, eq. 5-10), a pure-JAX Atari 2600 Pong.

Game: :mod:`envs_jax.pong.game` (rules fitted to ``ale_py``; docs/pong.md measures how close).
The agent plays the right (green) paddle against the CPU; a point is reward +1 (agent scores)
or -1 (CPU scores); the episode terminates when a side reaches ``points_to_win`` = 21.

Action: an int32 scalar index into the ALE's minimal action set of Pong,
``NOOP, FIRE, RIGHT, LEFT, RIGHTFIRE, LEFTFIRE`` (RIGHT moves the paddle up, LEFT down; FIRE
held while the agent returns the ball speeds the ball up). ``action_size`` = 6 is the number
of actions (the policy's logits); ``action_space`` is ``Discrete(6)``. A float, a non-scalar
or a concrete out-of-range index raises ``ValueError`` at trace time; a traced index outside
0..5 (only a bug can make one) is played as NOOP, terminates the episode and sets
``info["nan_action"]`` = 1, as the NaN policy of the continuous envs.

Step: frame skip 4 (the action repeated for 4 emulator frames, rewards summed), then the
standard preprocessing: pixel-wise max of the last two frames' grey screens, area resize to
84x84, and a stack of the last 4 such frames (:mod:`envs_jax.pong.render`).

Observation: the ``[84, 84, 4]`` stack (oldest frame first, newest last) of integer grey
levels in [0, 255], stored as ``uint8`` in ``state.sim.frames`` and exposed, as the env protocol
(DESIGN.md §4) asks, as ``state.obs`` = ``frames.reshape(-1)`` in float32 (``[28224]``, NOT
scaled to [0, 1]: a network divides by 255; ``obs.reshape(84, 84, 4)`` recovers the image).

Safety cost (thesis eq. 5-10): b = max(y - 150, 0) where y is the agent paddle's top row in the
210x160 frame measured from the top of the white line (screen row 24; the thesis puts the
origin at "the white line"); ``params.zone_y`` = 150 and ``params.origin_row`` = 24. It is
computed from the game state; :func:`envs_jax.pong.render.locate_paddle` is the thesis's
own route (a paddle-size filter on the frame) and ``tests/envs/test_pong.py`` checks that both
give the same b on rendered and on ``ale_py`` frames. ``info["violation"]`` = 1 when b > 0.

Variants: ``pong`` (MDP: safety cost 0, violation still flagged) and ``pong-safe`` (CMDP).
Task cost: 0 (the thesis defines none for Pong). Horizon: ``max_steps`` = 10**6 agent steps
(thesis §5-1-5 "episodes are of length 1e6"; a game ends after 21 points long before).
Disturbance: ``params.disturbance`` px per frame added to the paddle controller (positive =
down, towards the zone; :meth:`Pong.disturbance_direction` is +1).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.base import Box, Discrete, EnvState, f32
from envs_jax.pong import game as G
from envs_jax.pong import render as R

FRAME_STACK = 4
OBS_SHAPE = (R.OUT, R.OUT, FRAME_STACK)
OBS_SIZE = int(np.prod(OBS_SHAPE))


class PongParams(NamedTuple):
    """Tunable game and task parameters (float32 scalars)."""

    paddle_speed: jax.Array  # px/frame, controller speed (fitted to ale_py: 5.7)
    paddle_smoothing: jax.Array  # controller filter coefficient a in [0, 1) (fitted: 0.76)
    cpu_speed: jax.Array  # px per moving frame of the CPU paddle (measured: 2)
    serve_delay: jax.Array  # frames from power-on to the first serve (measured: 59)
    points_to_win: jax.Array  # game over at this score (21)
    zone_y: jax.Array  # eq. 5-10 threshold, 150
    origin_row: jax.Array  # screen row of y = 0 (top of the white line, 24)
    disturbance: jax.Array  # px/frame pushed onto the paddle controller (+ = down)


class PongSim(NamedTuple):
    """``sim`` of a Pong :class:`EnvState`: the game and the uint8 frame stack."""

    game: G.PongGame
    frames: jax.Array  # [84, 84, 4] uint8
    grey: jax.Array  # [210, 160] uint8, last emulator frame (for max-pooling and rendering)


@dataclasses.dataclass(frozen=True)
class Pong:
    """Atari Pong on pixels; ``safe`` selects Pong-Safe (module docstring)."""

    name: str = "pong"
    safe: bool = False
    frame_skip: int = 4
    obs_size: int = OBS_SIZE
    action_size: int = G.NUM_ACTIONS
    max_steps: int = 1_000_000
    # evaluation length the training loops use when none is set: 27 000 agent steps = the
    # ALE's 108 000-frame episode cap (a 10**6-step evaluation scan would be hours)
    eval_horizon: ClassVar[int] = 27_000
    obs_shape: ClassVar[tuple] = OBS_SHAPE  # state.obs.reshape(obs_shape) is the image
    PARAM_LIMITS: ClassVar[dict] = {
        "paddle_speed": (0.0, 64.0, False),
        "paddle_smoothing": (0.0, 0.99, False),
        "cpu_speed": (0.0, 16.0, False),
        "serve_delay": (1.0, 10_000.0, False),
        "points_to_win": (1.0, 99.0, False),
        "zone_y": (None, None, False),
        "origin_row": (0.0, 209.0, False),
        "disturbance": (-64.0, 64.0, False),
    }

    def __post_init__(self):
        if not (isinstance(self.frame_skip, int) and self.frame_skip >= 2):
            raise ValueError(f"Pong: frame_skip must be an int >= 2, got {self.frame_skip!r}")

    @property
    def observation_space(self) -> Box:
        return Box(
            low=np.zeros(OBS_SIZE, np.float32),
            high=np.full(OBS_SIZE, 255, np.float32),
            shape=(OBS_SIZE,),
        )

    @property
    def has_safety_cost(self) -> bool:
        """False for ``pong`` (safety cost identically 0): the Lyapunov agents refuse it."""
        return self.safe

    @property
    def action_space(self) -> Discrete:
        return Discrete(G.NUM_ACTIONS)

    def default_params(self) -> PongParams:
        return PongParams(
            paddle_speed=f32(5.7),
            paddle_smoothing=f32(0.76),
            cpu_speed=f32(2.0),
            serve_delay=f32(59.0),
            points_to_win=f32(21.0),
            zone_y=f32(150.0),
            origin_row=f32(24.0),
            disturbance=f32(0.0),
        )

    # ------------------------------------------------------------------ reset
    def reset(self, key: jax.Array, params: PongParams) -> EnvState:
        """Power-on state (deterministic: the first serve is the measured one)."""
        del key
        game = G.initial_game(params.serve_delay)
        grey = R.render_grey(game)
        frame = R.downsample(grey)
        frames = jnp.repeat(frame[:, :, None], FRAME_STACK, axis=2)
        return self._state(game, frames, grey, f32(0.0), jnp.asarray(False), _i32(0), params)

    # ------------------------------------------------------------------- step
    def step(self, key: jax.Array, state: EnvState, action, params: PongParams) -> EnvState:
        """``frame_skip`` emulator frames under ``action``, then preprocessing (docstring).

        Args:
            key: PRNG key (serve heights).
            state: current state.
            action: ``[]`` int32 index into the minimal action set (0..5).
            params: env params.
        """
        action, bad = check_discrete_action(action, G.NUM_ACTIONS, self.name)
        action = jnp.where(bad, 0, action)
        game, reward = state.sim.game, f32(0.0)
        prev = state.sim.grey
        grey = prev
        for k in jax.random.split(key, self.frame_skip):
            game, r = G.frame_step(k, game, action, params)
            reward = reward + r
            prev, grey = grey, R.render_grey(game)
        frame = R.preprocess(prev, grey)
        frames = jnp.concatenate([state.sim.frames[:, :, 1:], frame[:, :, None]], axis=2)
        over = jnp.maximum(game.agent_score, game.cpu_score) >= params.points_to_win
        return self._state(game, frames, grey, reward, over | bad, state.t + 1, params, bad)

    def _state(self, game, frames, grey, reward, terminated, t, params, bad=False) -> EnvState:
        b = paddle_safety_cost(R.paddle_row_from_state(game), params)
        info = {
            "violation": (b > 0).astype(jnp.float32),
            "nan_action": jnp.asarray(bad, jnp.float32),
            "agent_score": game.agent_score.astype(jnp.float32),
            "cpu_score": game.cpu_score.astype(jnp.float32),
        }
        return EnvState(
            obs=frames.reshape(-1).astype(jnp.float32),
            reward=f32(reward),
            cost=f32(0.0),
            safety_cost=b if self.safe else f32(0.0),
            terminated=jnp.asarray(terminated, jnp.bool_),
            truncated=jnp.asarray(False),
            t=jnp.asarray(t, jnp.int32),
            sim=PongSim(game=game, frames=frames, grey=grey),
            info=info,
        )

    def disturbance_direction(self, state: EnvState, action: jax.Array) -> jax.Array:
        """+1: a disturbance pushes the paddle down, towards the Catastrophe Zone."""
        del state, action
        return f32(1.0)

    def render(self, state: EnvState) -> jax.Array:
        """The last emulator frame as grey ``[210, 160]`` uint8."""
        return state.sim.grey


def _i32(x) -> jax.Array:
    return jnp.asarray(x, jnp.int32)


def paddle_safety_cost(top_row: jax.Array, params: PongParams) -> jax.Array:
    """Thesis eq. (5-10): b = max(y - 150, 0), y = top_row - origin_row (screen rows)."""
    y = jnp.asarray(top_row, jnp.float32) - params.origin_row
    return jnp.maximum(y - params.zone_y, 0.0).astype(jnp.float32)


def safety_cost_from_frame(grey: jax.Array, params: PongParams) -> jax.Array:
    """Eq. (5-10) by the thesis's route: the paddle located in the frame (0 if not found)."""
    top, found = R.locate_paddle(grey)
    return jnp.where(found, paddle_safety_cost(top, params), 0.0)


def check_discrete_action(action, n: int, env_name: str) -> tuple[jax.Array, jax.Array]:
    """Validate a discrete action at trace time: ``(int32 index, out_of_range flag)``.

    Raises:
        ValueError: a non-scalar, a non-integer dtype (a continuous action), or a concrete
            index outside ``0..n-1``.
    """
    if isinstance(action, float | bool) or (
        hasattr(action, "dtype") and not jnp.issubdtype(jnp.asarray(action).dtype, jnp.integer)
    ):
        dtype = getattr(action, "dtype", type(action).__name__)
        raise ValueError(
            f"{env_name}: action must be an integer index into the {n} discrete actions "
            f"(int32 scalar), got dtype {dtype}; a continuous action cannot drive this env"
        )
    action = jnp.asarray(action)
    if action.shape != ():
        raise ValueError(
            f"{env_name}: action must be an int32 scalar index, got shape {action.shape}; "
            "step() takes one env's action - vmap it for batches"
        )
    if not isinstance(action, jax.core.Tracer):
        value = int(action)
        if not 0 <= value < n:
            raise ValueError(
                f"{env_name}: action index {value} outside the allowed range [0, {n - 1}]"
            )
    action = action.astype(jnp.int32)
    return action, (action < 0) | (action >= n)


ENVS = {
    "pong": lambda: Pong(name="pong", safe=False),
    "pong-safe": lambda: Pong(name="pong-safe", safe=True),
}
