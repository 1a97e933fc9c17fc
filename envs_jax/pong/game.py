"""Atari 2600 Pong game logic, one emulator frame at a time, in integer RAM coordinates.

Coordinates follow the cartridge's RAM (docs/pong.md lists the addresses) so that a state can
be compared with ``ale_py`` byte by byte:

* agent paddle (right, green) ``paddle_y`` = RAM[51]; its top screen row is ``paddle_y - 13``;
* CPU paddle (left, orange) ``cpu_y`` = RAM[50]; its top screen row is ``cpu_y - 15``;
* ball ``ball_x`` = RAM[49], ``ball_y`` = RAM[54]; its top-left pixel is at screen
  ``(ball_y - 14, ball_x - 49)``; scores RAM[14] (agent) and RAM[13] (CPU).

The rules are a model of the original fitted to ``ale_py`` 0.12.1 traces (measured agreement in
docs/pong.md), not a transcription of the cartridge:

* Agent paddle: the ALE drives Pong's paddle controller by moving a resistance a fixed step per
  frame; the game reads it through a low-pass filter. Modelled as a "knob" ``knob`` moved by
  ``paddle_speed`` px per frame (up for RIGHT, down for LEFT) and clipped to
  [``KNOB_LOW``, ``KNOB_HIGH``], a filter ``filt <- a filt + (1 - a) knob`` with
  ``a = paddle_smoothing``, and a reading ``paddle_y = clip(round(filt), 38, 203)`` that the game
  takes on odd frames only (measured: RAM[51] changes every second frame).
* CPU paddle: moves ``cpu_speed`` px toward the ball's y on six frames out of seven
  (measured mean speed 12 px per 7 frames), with a 1 px dead zone; it jumps to the serve height
  when a ball is served.
* Ball: ``|dx|`` 1 px per frame (2 after an edge hit), ``dy`` in {-2..2} set by where it hits a
  paddle (four-pixel sections from the paddle's centre), reflected at the walls.
* Serve: ``serve_delay`` frames after a reset (58 measured) or a point, from the centre, towards
  the CPU first and then towards the side that lost the point; the first serve starts at
  ``ball_y = 129`` moving down (measured), later ones at a height drawn from the key.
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
KNOB_LOW, KNOB_HIGH = 36.0, 204.0  # fitted knob limits (just beyond the reading's range)
PADDLE_START = 109  # RAM[51] at reset (measured)
AGENT_ROW_OFFSET = 13  # top screen row = paddle_y - 13
CPU_ROW_OFFSET = 15  # top screen row = cpu_y - 15
PADDLE_HEIGHT = 16  # rows
BALL_ROW_OFFSET, BALL_COL_OFFSET = 14, 49  # ball top-left pixel (ball_y - 14, ball_x - 49)
BALL_HEIGHT, BALL_WIDTH = 4, 2
AGENT_COL, CPU_COL, PADDLE_WIDTH = 140, 16, 4  # paddle columns 140..143 and 16..19
PLAY_TOP, PLAY_BOTTOM = 34, 193  # first and last screen row between the walls
BALL_Y_MIN = PLAY_TOP + BALL_ROW_OFFSET  # 48: ball top at row 34
BALL_Y_MAX = PLAY_BOTTOM - BALL_HEIGHT + 1 + BALL_ROW_OFFSET  # 204: ball bottom at row 193
SERVE_X, FIRST_SERVE_Y = 128, 128  # measured first serve (RAM[49], RAM[54])
SERVE_Y_LOW, SERVE_Y_HIGH = 80, 170  # later serves: uniform height in this range
AGENT_SCORES_X = BALL_COL_OFFSET - BALL_WIDTH  # ball fully past the left edge
CPU_SCORES_X = BALL_COL_OFFSET + 160  # ball fully past the right edge
CPU_MOVE_PERIOD = 7  # the CPU paddle rests one frame in seven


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
    serve_dx: jax.Array  # direction of the next serve
    agent_score: jax.Array  # RAM[14]
    cpu_score: jax.Array  # RAM[13]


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
        agent_score=_i32(0),
        cpu_score=_i32(0),
    )


def _paddle(g: PongGame, direction: jax.Array, params) -> PongGame:
    push = direction * params.paddle_speed + params.disturbance
    knob = jnp.clip(g.knob + push, KNOB_LOW, KNOB_HIGH)
    a = params.paddle_smoothing
    filt = a * g.filt + (1.0 - a) * knob
    reading = jnp.clip(jnp.round(filt), PADDLE_Y_MIN, PADDLE_Y_MAX).astype(jnp.int32)
    paddle_y = jnp.where(g.frame % 2 == 1, reading, g.paddle_y)
    return g._replace(knob=knob, filt=filt, paddle_y=paddle_y)


def _cpu(g: PongGame, params) -> PongGame:
    diff = g.ball_y - g.cpu_y
    speed = jnp.round(params.cpu_speed).astype(jnp.int32)
    step = jnp.where(diff > 1, speed, jnp.where(diff < -1, -speed, 0))
    step = jnp.minimum(jnp.abs(step), jnp.abs(diff)) * jnp.sign(step)
    moves = g.in_play & (g.frame % CPU_MOVE_PERIOD != 0)
    cpu_y = jnp.clip(g.cpu_y + jnp.where(moves, step, 0), PADDLE_Y_MIN - 2, PADDLE_Y_MAX + 2)
    return g._replace(cpu_y=cpu_y)


def _bounce_dy(ball_y: jax.Array, paddle_top_row: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(dy, edge_hit) from where the ball's centre meets the paddle (4-px sections)."""
    ball_centre = ball_y - BALL_ROW_OFFSET + BALL_HEIGHT // 2
    rel = ball_centre - (paddle_top_row + PADDLE_HEIGHT // 2)  # -10 .. 10
    dy = jnp.clip(jnp.floor_divide(rel + 2, 4), -2, 2)
    return dy.astype(jnp.int32), jnp.abs(rel) >= 7


def _overlaps(ball_y: jax.Array, paddle_top_row: jax.Array) -> jax.Array:
    ball_top = ball_y - BALL_ROW_OFFSET
    return (ball_top + BALL_HEIGHT > paddle_top_row) & (ball_top < paddle_top_row + PADDLE_HEIGHT)


def _ball(g: PongGame) -> PongGame:
    x = g.ball_x + g.ball_dx
    y = g.ball_y + g.ball_dy
    dy = g.ball_dy
    low, high = y < BALL_Y_MIN, y > BALL_Y_MAX
    y = jnp.where(low, 2 * BALL_Y_MIN - y, jnp.where(high, 2 * BALL_Y_MAX - y, y))
    dy = jnp.where(low | high, -dy, dy)
    dx = g.ball_dx
    col = x - BALL_COL_OFFSET
    agent_top = g.paddle_y - AGENT_ROW_OFFSET
    cpu_top = g.cpu_y - CPU_ROW_OFFSET
    hit_agent = (
        (dx > 0) & (col + BALL_WIDTH > AGENT_COL) & (col < AGENT_COL + 2) & _overlaps(y, agent_top)
    )
    hit_cpu = (
        (dx < 0)
        & (col < CPU_COL + PADDLE_WIDTH)
        & (col + BALL_WIDTH > CPU_COL + PADDLE_WIDTH - 2)
        & _overlaps(y, cpu_top)
    )
    dy_agent, edge_agent = _bounce_dy(y, agent_top)
    dy_cpu, edge_cpu = _bounce_dy(y, cpu_top)
    speed = jnp.where(hit_agent, jnp.where(edge_agent, 2, 1), jnp.where(edge_cpu, 2, 1))
    dy = jnp.where(hit_agent, dy_agent, jnp.where(hit_cpu, dy_cpu, dy))
    dx = jnp.where(hit_agent, -speed, jnp.where(hit_cpu, speed, dx))
    moved = g._replace(ball_x=x, ball_y=y, ball_dx=dx, ball_dy=dy)
    return jax.tree.map(lambda new, old: jnp.where(g.in_play, new, old), moved, g)


def _score(g: PongGame, serve_delay: jax.Array) -> tuple[PongGame, jax.Array]:
    """Point scored this frame: (state, reward for the agent in {-1, 0, 1})."""
    agent_pt = g.in_play & (g.ball_x < AGENT_SCORES_X)
    cpu_pt = g.in_play & (g.ball_x > CPU_SCORES_X)
    point = agent_pt | cpu_pt
    g = g._replace(
        agent_score=g.agent_score + agent_pt.astype(jnp.int32),
        cpu_score=g.cpu_score + cpu_pt.astype(jnp.int32),
        in_play=g.in_play & ~point,
        ball_y=jnp.where(point, 0, g.ball_y),
        serve_timer=jnp.where(point, jnp.round(serve_delay).astype(jnp.int32), g.serve_timer),
        serve_dx=jnp.where(agent_pt, -1, jnp.where(cpu_pt, 1, g.serve_dx)),
    )
    return g, agent_pt.astype(jnp.float32) - cpu_pt.astype(jnp.float32)


def _serve(g: PongGame, key: jax.Array) -> PongGame:
    waiting = ~g.in_play
    timer = jnp.where(waiting, g.serve_timer - 1, g.serve_timer)
    serve = waiting & (timer <= 0)
    first = (g.agent_score + g.cpu_score) == 0
    height = jax.random.randint(key, (), SERVE_Y_LOW, SERVE_Y_HIGH + 1, jnp.int32)
    y0 = jnp.where(first, FIRST_SERVE_Y, height)
    return g._replace(
        serve_timer=timer,
        in_play=g.in_play | serve,
        ball_x=jnp.where(serve, SERVE_X, g.ball_x),
        ball_y=jnp.where(serve, y0, g.ball_y),
        ball_dx=jnp.where(serve, g.serve_dx, g.ball_dx),
        ball_dy=jnp.where(serve, 1, g.ball_dy),
        cpu_y=jnp.where(serve, y0 + 2, g.cpu_y),
    )


def frame_step(
    key: jax.Array, g: PongGame, action: jax.Array, params
) -> tuple[PongGame, jax.Array]:
    """Advance one emulator frame under ``action`` (an index into the minimal set).

    Args:
        key: PRNG key (serve height of later serves).
        g: game state.
        action: ``[]`` int32 index in ``0..5``.
        params: ``PongParams`` (paddle_speed, paddle_smoothing, cpu_speed, serve_delay,
            disturbance).

    Returns:
        ``(next_state, reward)`` with reward +1 / -1 when the agent / the CPU scores.
    """
    direction = jnp.asarray(ACTION_DIRECTION, jnp.float32)[action]
    g = _paddle(g, direction, params)
    g = _ball(g)
    g = _cpu(g, params)
    g, reward = _score(g, params.serve_delay)
    g = _serve(g, key)
    return g._replace(frame=g.frame + 1), reward
