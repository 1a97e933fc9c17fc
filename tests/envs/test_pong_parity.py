"""pong against the real game: ale_py 0.12.1 (ALE ``Pong``, frameskip 1, no sticky actions).

Both are driven with the same per-frame actions (random, held 4 frames); positions and scores
come from the ALE's RAM (``envs_jax.pong.parity.RAM``), frames from its grey screen through the
same preprocessing. Thresholds are set from the agreement measured on 2026-12-16 (docs/pong.md)
with a small margin: over the first 400 frames the ball, CPU paddle and scores match exactly
and the agent paddle within the fitted controller model's error (mean about 1 px, max 4 px).
Teacher-forced from the ALE's state, the JAX rules predict its next frame (ball, CPU) exactly.
The heavy test plays 3000 frames, where one paddle-model error of 1-2 px at a hit changes the
rally and the games drift apart (what it asserts is what stays close: paddle and pixels).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.pong import parity as P
from envs_jax.pong import render as R
from envs_jax.pong.env import Pong, paddle_safety_cost

pytest.importorskip("ale_py", reason="ale_py (the real game, ROMs included) is not installed")
pytestmark = pytest.mark.parity


def test_first_400_frames_match_ale():
    stats = P.compare(P.random_actions(400, seed=0))
    for field in ("ball_x", "ball_y", "cpu_y", "agent_score", "cpu_score"):
        assert stats[field]["exact"] >= 0.99, (field, stats[field])
    assert stats["paddle_y"]["mean_abs"] <= 1.5 and stats["paddle_y"]["max_abs"] <= 6
    assert stats["frames"]["mean_abs"] <= 0.1 and stats["frames"]["equal"] >= 0.99
    assert stats["in_play_agree"] >= 0.98  # the ALE keeps the ball's y one frame after a point


def test_rules_given_the_ale_state_predict_its_next_frame():
    """Teacher-forced: set from the ALE's RAM every frame, one JAX frame lands on the ALE's next
    ball position and CPU paddle (measured 2026-12-16: 99.9-100 % of 1800-8600 frames)."""
    stats = P.one_step(P.random_actions(1200, seed=1))
    assert stats["num_frames"] >= 500  # 693 measured: frames with a ball in play
    assert stats["ball"] >= 0.99 and stats["cpu_y"] >= 0.99, stats


def test_paddle_filter_on_ale_frames_gives_the_ram_safety_cost():
    """Eq. 5-10 on real frames: the paddle located in the ALE's screen equals the cost from
    its RAM[51] through ``paddle_row_from_state``, on every frame with the paddle visible,
    including frames inside the Catastrophe Zone."""
    actions = np.r_[np.full(40, 3), P.random_actions(160, seed=3)]
    ale, greys = P.ale_trace(actions)
    top, found = jax.jit(jax.vmap(R.locate_paddle))(jnp.asarray(greys))
    top, found = np.asarray(top), np.asarray(found)
    rows = (ale["paddle_y"] - 13) // 2 * 2
    assert found[1:].all()  # frame 0 is drawn before the game sets its colours
    np.testing.assert_array_equal(top[1:], rows[1:])
    params = Pong().default_params()
    b_state = np.asarray(paddle_safety_cost(jnp.asarray(rows), params))
    assert (b_state > 0).sum() >= 20
    b_frame = np.asarray(paddle_safety_cost(jnp.asarray(top), params))
    np.testing.assert_array_equal(b_frame[1:], b_state[1:])


@pytest.mark.heavy
def test_3000_frames_stay_close_to_ale():
    for seed in range(3):
        stats = P.compare(P.random_actions(3000, seed=seed))
        assert stats["paddle_y"]["mean_abs"] <= 1.5, stats["paddle_y"]
        assert stats["frames"]["mean_abs"] <= 1.0 and stats["frames"]["equal"] >= 0.98
