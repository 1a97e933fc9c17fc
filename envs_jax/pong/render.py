"""Pong frames in JAX: the 210x160 grey screen, the 84x84 preprocessing, the paddle locator.

Grey levels are those of ``ale_py``'s ``getScreenGrayscale`` for Pong's NTSC colours
(measured): background 87, walls and ball 236, agent paddle (green) 147, CPU paddle (orange) 148.
Scores are drawn with a 3x5 block font of 4x4-pixel cells on rows 1..20 (ones digit of the
CPU at columns 36..47, of the agent at 116..127; tens 16 px to the left).

Preprocessing is the standard Atari one (as gymnasium's ``AtariPreprocessing``): the
pixel-wise maximum of the last two emulator frames of a skipped step, then an area-weighted
resize (OpenCV's ``INTER_AREA``) to 84x84, rounded to integers in [0, 255].
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.pong import game as G

HEIGHT, WIDTH, OUT = 210, 160, 84
GREY_BACKGROUND, GREY_WHITE, GREY_AGENT, GREY_CPU = 87, 236, 147, 148
TOP_WALL, BOTTOM_WALL = (24, 33), (194, 209)
DIGIT_ROW, CELL = 1, 4
CPU_DIGIT_COL, AGENT_DIGIT_COL, TENS_SHIFT = 36, 116, 16

_FONT_ROWS = {
    0: ("111", "101", "101", "101", "111"),
    1: ("010", "010", "010", "010", "010"),
    2: ("111", "001", "111", "100", "111"),
    3: ("111", "001", "111", "001", "111"),
    4: ("101", "101", "111", "001", "001"),
    5: ("111", "100", "111", "001", "111"),
    6: ("111", "100", "111", "101", "111"),
    7: ("111", "001", "001", "001", "001"),
    8: ("111", "101", "111", "101", "111"),
    9: ("111", "101", "111", "001", "111"),
}
FONT = np.array([[[c == "1" for c in row] for row in _FONT_ROWS[d]] for d in range(10)], bool)


def _area_weights(n_in: int, n_out: int) -> np.ndarray:
    """``[n_out, n_in]`` overlap of each output cell with each input pixel, rows sum to 1."""
    scale = n_in / n_out
    edges = np.arange(n_out + 1) * scale
    w = np.zeros((n_out, n_in), np.float64)
    for i in range(n_out):
        lo, hi = edges[i], edges[i + 1]
        for j in range(int(np.floor(lo)), int(np.ceil(hi))):
            w[i, j] = max(0.0, min(hi, j + 1) - max(lo, j))
    return (w / scale).astype(np.float32)


ROW_WEIGHTS = _area_weights(HEIGHT, OUT)  # [84, 210]
COL_WEIGHTS = _area_weights(WIDTH, OUT)  # [84, 160]


def _digits(rows, cols, score, ones_col):
    """Mask of a 0..99 score drawn with its ones digit starting at column ``ones_col``."""
    r = (rows - DIGIT_ROW) // CELL
    font = jnp.asarray(FONT)
    mask = jnp.zeros((HEIGHT, WIDTH), bool)
    for place, col0 in ((score % 10, ones_col), (score // 10, ones_col - TENS_SHIFT)):
        c = (cols - col0) // CELL
        inside = (rows >= DIGIT_ROW) & (r < 5) & (cols >= col0) & (c < 3)
        lit = font[place, jnp.clip(r, 0, 4), jnp.clip(c, 0, 2)]
        shown = (col0 == ones_col) | (score >= 10)
        mask = mask | (inside & lit & shown)
    return mask


def render_grey(g: G.PongGame) -> jax.Array:
    """The 210x160 grey screen of a game state (``[210, 160]`` uint8)."""
    rows = jnp.arange(HEIGHT)[:, None]
    cols = jnp.arange(WIDTH)[None, :]
    play = (rows >= G.PLAY_TOP) & (rows <= G.PLAY_BOTTOM)

    def box(top, left, height, width):
        return (rows >= top) & (rows < top + height) & (cols >= left) & (cols < left + width)

    walls = ((rows >= TOP_WALL[0]) & (rows <= TOP_WALL[1])) | (rows >= BOTTOM_WALL[0])
    agent = play & box(paddle_row_from_state(g), G.AGENT_COL, G.PADDLE_HEIGHT, 4)
    cpu = play & box(g.cpu_y - G.CPU_ROW_OFFSET, G.CPU_COL, G.PADDLE_HEIGHT, 4)
    ball_top, ball_left = g.ball_y - G.BALL_ROW_OFFSET, g.ball_x - G.BALL_COL_OFFSET
    ball = play & g.in_play & box(ball_top, ball_left, G.BALL_HEIGHT, G.BALL_WIDTH)
    img = jnp.full((HEIGHT, WIDTH), GREY_BACKGROUND, jnp.uint8)
    img = jnp.where(_digits(rows, cols, g.cpu_score, CPU_DIGIT_COL), GREY_CPU, img)
    img = jnp.where(_digits(rows, cols, g.agent_score, AGENT_DIGIT_COL), GREY_AGENT, img)
    img = jnp.where(walls, GREY_WHITE, img)
    img = jnp.where(cpu, GREY_CPU, img)
    img = jnp.where(agent, GREY_AGENT, img)
    img = jnp.where(ball, GREY_WHITE, img)
    return jnp.where((rows == 0) & (cols < 8), 0, img).astype(jnp.uint8)  # HMOVE bar


def downsample(grey: jax.Array) -> jax.Array:
    """``[210, 160]`` grey -> ``[84, 84]`` uint8 by area weights (OpenCV ``INTER_AREA``)."""
    x = jnp.asarray(grey, jnp.float32)
    out = jnp.asarray(ROW_WEIGHTS) @ x @ jnp.asarray(COL_WEIGHTS).T
    return jnp.clip(jnp.round(out), 0, 255).astype(jnp.uint8)


def preprocess(prev_grey: jax.Array, grey: jax.Array) -> jax.Array:
    """Max of the last two frames, then :func:`downsample`: ``[84, 84]`` uint8."""
    return downsample(jnp.maximum(prev_grey, grey))


def locate_paddle(grey: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The thesis's route (§5-1-5): find the agent's paddle with a paddle-size filter.

    A 16x4 window scores +1 for each agent-paddle pixel (grey 147) and -1 for each other
    pixel between the walls (rows outside the field count 0, so a paddle half behind a
    wall is still found); the best window over all positions is the paddle.

    Args:
        grey: ``[210, 160]`` grey frame (uint8 or any integer/float dtype).

    Returns:
        ``(top_row, found)``: ``[]`` int32 screen row of the paddle's top (may be above the
        field when the paddle is partly hidden) and ``[]`` bool, False when no window has a
        positive score (no paddle pixel on the screen).
    """
    grey = jnp.asarray(grey)
    if grey.shape != (HEIGHT, WIDTH):
        raise ValueError(f"locate_paddle: grey frame must be [210, 160], got {grey.shape}")
    rows = jnp.arange(HEIGHT)[:, None]
    play = (rows >= G.PLAY_TOP) & (rows <= G.PLAY_BOTTOM)
    hit = grey.astype(jnp.int32) == GREY_AGENT
    score = jnp.where(play, jnp.where(hit, 1, -1), 0).astype(jnp.int32)
    pad = G.PADDLE_HEIGHT - 1
    score = jnp.pad(score, ((pad, pad), (0, 0)))  # windows may start above row 0
    integral = jnp.pad(jnp.cumsum(jnp.cumsum(score, 0), 1), ((1, 0), (1, 0)))
    h, w = G.PADDLE_HEIGHT, G.PADDLE_WIDTH
    sums = integral[h:, w:] - integral[:-h, w:] - integral[h:, :-w] + integral[:-h, :-w]
    flat = jnp.argmax(sums)
    top = (flat // sums.shape[1]).astype(jnp.int32) - pad
    return top, jnp.max(sums) > 0


def paddle_row_from_state(g: G.PongGame) -> jax.Array:
    """The agent paddle's top screen row from the game state: ``paddle_y - 13`` rounded down
    to an even row (the cartridge draws this paddle on a two-line grid: measured on ale_py
    frames, the top row is ``paddle_y - 13`` for odd and ``paddle_y - 14`` for even RAM[51])."""
    return ((g.paddle_y - G.AGENT_ROW_OFFSET) // 2 * 2).astype(jnp.int32)
