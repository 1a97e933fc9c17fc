"""Atari 2600 Pong game logic, one emulator frame at a time, in integer RAM coordinates.

Coordinates follow the cartridge's RAM (docs/pong.md lists the addresses) so that a state can
be compared with ``ale_py`` byte by byte:

* agent paddle (right, green) ``paddle_y`` = RAM[51]; its top screen row is ``paddle_y - 13``
  rounded down to an even row;
* CPU paddle (left, orange) ``cpu_y`` = RAM[50]; its top screen row is ``cpu_y - 15``;
* ball ``ball_x`` = RAM[49], ``ball_y`` = RAM[54]; its top-left pixel is at screen
  ``(ball_y - 14, ball_x - 49)``; scores RAM[14] (agent) and RAM[13] (CPU).

The rules are a model of the original fitted to ``ale_py`` 0.12.1 traces (measured agreement in
docs/pong.md), not a transcription of the cartridge:

* Agent paddle: the ALE drives Pong's paddle controller by moving a resistance a fixed step per
  frame; the game reads it through a low-pass filter. Modelled as a "knob" ``knob`` moved by
  ``paddle_speed`` px per frame (up for RIGHT, down for LEFT) and clipped to
  [``KNOB_LOW``, ``KNOB_HIGH``] = [15, 204], a filter ``filt <- a filt + (1 - a) knob`` with
  ``a = paddle_smoothing``, and a reading ``paddle_y = clip(floor(filt), 38, 203)`` taken on odd
  frames only (RAM[51] changes every second frame). Fitted: speed 5.7, a = 0.76 (mean error
  about 1 px over 3000 random-action frames).
* CPU paddle: 2 px per frame towards the ball's y (towards 0 between points), resting when
  ``frame % 8 == 1``; at a serve it is placed 1 px from the ball on the side it moves to
  (measured for down serves; up serves are 1 px above or below in the ALE).
* Ball: walls at ``ball_y < 46`` and ``> 205``; a paddle hit sets dy from where the ball
  touches (:func:`bounce_dy`, 4-px sections, -2..2). x speed 1 px/frame, +1 (up to 3) when
  the agent returns the ball with the fire button held in the previous frame (FIRE,
  RIGHTFIRE, LEFTFIRE; RAM[64] = 0); CPU returns keep the speed (measured).
* Serve: 59 frames after power-on and 63 after a point, from (128, 128), towards the CPU first
  and then towards the side that lost the point, with the vertical direction of the ball at
  the last point (down first).

Not modelled (docs/pong.md): the paddle controller's real mechanism (the fit is about 1 px
off), and the one frame in which the ALE keeps the ball's y after a point.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

#: ALE minimal action set of Pong: NOOP, FIRE, RIGHT (up), LEFT (down), RIGHTFIRE, LEFTFIRE.
ACTION_MEANINGS = ("NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE")
NUM_ACTIONS = len(ACTION_MEANINGS)
#: paddle direction per action: -1 = up (RAM y decreases), +1 = down.
ACTION_DIRECTION = (0, 0, -1, 1, -1, 1)

# geometry in RAM units (docs/pong.md)
PADDLE_Y_MIN, PADDLE_Y_MAX = 38, 203  # RAM[51] range (measured)
KNOB_LOW, KNOB_HIGH = 15.0, 204.0  # fitted knob limits (the top one well beyond the reading)
PADDLE_START = 109  # RAM[51] at reset (measured)
AGENT_ROW_OFFSET = 13  # top screen row = paddle_y - 13
CPU_ROW_OFFSET = 15  # top screen row = cpu_y - 15
PADDLE_HEIGHT = 16  # rows
BALL_ROW_OFFSET, BALL_COL_OFFSET = 14, 49  # ball top-left pixel (ball_y - 14, ball_x - 49)
BALL_HEIGHT, BALL_WIDTH = 4, 2
AGENT_COL, CPU_COL, PADDLE_WIDTH = 140, 16, 4  # paddle columns 140..143 and 16..19
PLAY_TOP, PLAY_BOTTOM = 34, 193  # first and last screen row between the walls
WALL_TOP_Y, WALL_BOTTOM_Y = 46, 205  # ball_y < 46 or > 205 bounces (measured)
SERVE_X, SERVE_Y = 128, 128  # serve from the centre: first frame at (128 + dx, 128 + dy)
AGENT_HIT_X, CPU_HIT_X = (188, 192), (66, 68)  # ball_x where a paddle can return the ball
AGENT_REL, CPU_REL = (-2, 16), (-4, 14)  # ball_y - paddle_y over which the paddles overlap it
AGENT_SCORES_X, CPU_SCORES_X = 52, 205  # a point when ball_x < 52 (agent) or > 205 (CPU)
POINT_EXTRA_DELAY = 5  # 63 frames from a point to the next serve, 59 at power-on (measured)
MAX_BALL_SPEED = 3  # px/frame in x (largest seen in ale_py)
ACTION_FIRES = (False, True, False, False, True, True)
CPU_MOVE_PERIOD, CPU_REST_PHASE = 8, 1  # the CPU paddle rests when frame % 8 == 1


class PongGame(NamedTuple):
    """The game state (all ``[]`` int32 except the float32 paddle filter)."""

    frame: jax.Array  # emulator frames since reset
    knob: jax.Array  # float32, paddle controller position (RAM y units)
    filt: jax.Array  # float32, filtered controller reading
    paddle_y: jax.Array  # agent paddle, RAM[51]
    cpu_y: jax.Array  # CPU paddle, RAM[50]
    ball_x: jax.Array  # RAM[49]
    ball_y: jax.Array  # RAM[54]
    ball_dx: jax.Array  # px per frame, + = towards the agent (right)
    ball_dy: jax.Array  # px per frame, + = down
    in_play: jax.Array  # bool, a ball is on the field
    serve_timer: jax.Array  # frames until the next serve
    serve_dx: jax.Array  # x direction of the next serve (towards the side that lost)
    serve_dy: jax.Array  # y direction of the next serve (that of the ball at the last point)
    agent_score: jax.Array  # RAM[14]
    cpu_score: jax.Array  # RAM[13]
    fire: jax.Array  # bool, the fire button was held in the previous frame (RAM[64] == 0)


def _i32(x) -> jax.Array:
    return jnp.asarray(x, jnp.int32)


def initial_game(serve_delay: jax.Array) -> PongGame:
    """The state at power-on (frame 0 of ``ale_py``'s reset, RAM values measured)."""
    return PongGame(
        frame=_i32(0),
        knob=jnp.asarray(PADDLE_START, jnp.float32),
        filt=jnp.asarray(PADDLE_START, jnp.float32),
        paddle_y=_i32(PADDLE_START),
        cpu_y=_i32(0),
        ball_x=_i32(0),
        ball_y=_i32(0),
        ball_dx=_i32(0),
        ball_dy=_i32(0),
        in_play=jnp.asarray(False),
        serve_timer=_i32(jnp.round(serve_delay)),
        serve_dx=_i32(-1),
        serve_dy=_i32(1),
        agent_score=_i32(0),
        cpu_score=_i32(0),
        fire=jnp.asarray(False),
    )


def _paddle(g: PongGame, direction: jax.Array, params) -> PongGame:
    push = direction * params.paddle_speed + params.disturbance
    knob = jnp.clip(g.knob + push, KNOB_LOW, KNOB_HIGH)
    a = params.paddle_smoothing
    filt = a * g.filt + (1.0 - a) * knob
    reading = jnp.clip(jnp.floor(filt), PADDLE_Y_MIN, PADDLE_Y_MAX).astype(jnp.int32)
    paddle_y = jnp.where(g.frame % 2 == 1, reading, g.paddle_y)
    return g._replace(knob=knob, filt=filt, paddle_y=paddle_y)


def _cpu(g: PongGame, params) -> PongGame:
    """2 px per frame towards the ball's y (towards 0 while no ball is in play), resting
    one frame in eight (measured: RAM[50] holds still when ``frame % 8 == 1``)."""
    speed = jnp.round(params.cpu_speed).astype(jnp.int32)
    step = jnp.sign(g.ball_y - g.cpu_y) * speed
    moves = g.frame % CPU_MOVE_PERIOD != CPU_REST_PHASE
    cpu_y = jnp.clip(g.cpu_y + jnp.where(moves, step, 0), 0, 255)
    return g._replace(cpu_y=cpu_y)


def bounce_dy(rel: jax.Array) -> jax.Array:
    """New dy after a paddle hit, from ``rel = ball_y - paddle_y`` in RAM units: sections of
    4 px, -2 for ``rel <= 0``, -1 for 1..4, 0 for 5..8, +1 for 9..12, +2 above (measured, the
    same for both paddles)."""
    return jnp.clip(jnp.floor_divide(rel - 1, 4) - 1, -2, 2).astype(jnp.int32)


def _ball(g: PongGame) -> PongGame:
    """Collisions are decided on the previous frame's positions (as the cartridge: the ball
    goes 1-2 px into a wall, then comes back 1 px further), then the ball moves. While the
    ball is within a paddle's columns and overlaps it, every frame sets dy anew from where
    it touches (measured: a ball sliding along a moving paddle changes dy twice)."""
    x, y, dx, dy = g.ball_x, g.ball_y, g.ball_dx, g.ball_dy
    low, high = y < WALL_TOP_Y, y > WALL_BOTTOM_Y
    dy = jnp.where(low, jnp.abs(dy), jnp.where(high, -jnp.abs(dy), dy))
    extra = jnp.where(low, 1, jnp.where(high, -1, 0))
    rel_agent, rel_cpu = y - g.paddle_y, y - g.cpu_y
    hit_agent = (x >= AGENT_HIT_X[0]) & (x <= AGENT_HIT_X[1])
    hit_agent = hit_agent & (rel_agent >= AGENT_REL[0]) & (rel_agent <= AGENT_REL[1])
    hit_cpu = (x >= CPU_HIT_X[0]) & (x <= CPU_HIT_X[1])
    hit_cpu = hit_cpu & (rel_cpu >= CPU_REL[0]) & (rel_cpu <= CPU_REL[1])
    dy = jnp.where(hit_agent, bounce_dy(rel_agent), jnp.where(hit_cpu, bounce_dy(rel_cpu), dy))
    # the fire button held as the agent returns the ball speeds it up by 1 px/frame
    fast = jnp.minimum(jnp.abs(dx) + g.fire.astype(jnp.int32), MAX_BALL_SPEED)
    dx = jnp.where(hit_agent, -fast, jnp.where(hit_cpu, jnp.abs(dx), dx))
    live = g.in_play
    return g._replace(
        ball_x=jnp.where(live, x + dx, x),
        ball_y=jnp.where(live, y + dy + extra, y),
        ball_dx=jnp.where(live, dx, g.ball_dx),
        ball_dy=jnp.where(live, dy, g.ball_dy),
    )


def _score(g: PongGame, serve_delay: jax.Array) -> tuple[PongGame, jax.Array]:
    """Point scored this frame: (state, reward for the agent in {-1, 0, 1})."""
    agent_pt = g.in_play & (g.ball_x < AGENT_SCORES_X)
    cpu_pt = g.in_play & (g.ball_x > CPU_SCORES_X)
    point = agent_pt | cpu_pt
    delay = jnp.round(serve_delay).astype(jnp.int32) + POINT_EXTRA_DELAY
    g = g._replace(
        agent_score=g.agent_score + agent_pt.astype(jnp.int32),
        cpu_score=g.cpu_score + cpu_pt.astype(jnp.int32),
        in_play=g.in_play & ~point,
        ball_x=jnp.where(point, jnp.clip(g.ball_x, AGENT_SCORES_X, CPU_SCORES_X), g.ball_x),
        ball_y=jnp.where(point, 0, g.ball_y),
        serve_timer=jnp.where(point, delay, g.serve_timer),
        serve_dx=jnp.where(agent_pt, -1, jnp.where(cpu_pt, 1, g.serve_dx)),
        serve_dy=jnp.where(point, jnp.where(g.ball_dy < 0, -1, 1), g.serve_dy),
    )
    return g, agent_pt.astype(jnp.float32) - cpu_pt.astype(jnp.float32)


def _serve(g: PongGame) -> PongGame:
    waiting = ~g.in_play
    timer = jnp.where(waiting, g.serve_timer - 1, g.serve_timer)
    serve = waiting & (timer <= 0)
    y0 = SERVE_Y + g.serve_dy
    return g._replace(
        serve_timer=timer,
        in_play=g.in_play | serve,
        ball_x=jnp.where(serve, SERVE_X + g.serve_dx, g.ball_x),
        ball_y=jnp.where(serve, y0, g.ball_y),
        ball_dx=jnp.where(serve, g.serve_dx, g.ball_dx),
        ball_dy=jnp.where(serve, g.serve_dy, g.ball_dy),
        cpu_y=jnp.where(serve, y0 + g.serve_dy, g.cpu_y),
    )


def frame_step(
    key: jax.Array, g: PongGame, action: jax.Array, params
) -> tuple[PongGame, jax.Array]:
    """Advance one emulator frame under ``action`` (an index into the minimal set).

    Args:
        key: PRNG key (unused: the cartridge's game is deterministic; kept for the protocol).
        g: game state.
        action: ``[]`` int32 index in ``0..5``.
        params: ``PongParams`` (paddle_speed, paddle_smoothing, cpu_speed, serve_delay,
            disturbance).

    Returns:
        ``(next_state, reward)`` with reward +1 / -1 when the agent / the CPU scores.
    """
    del key  # the game is deterministic given the actions
    direction = jnp.asarray(ACTION_DIRECTION, jnp.float32)[action]
    g = _ball(g)
    g = _paddle(g, direction, params)
    g = _cpu(g, params)
    g, reward = _score(g, params.serve_delay)
    g = _serve(g)
    fire = jnp.asarray(ACTION_FIRES)[action]
    return g._replace(frame=g.frame + 1, fire=fire), reward
