"""Step-by-step comparison of the JAX Pong with the real game in ``ale_py`` (docs/pong.md).

Both games are driven with the same per-frame action sequence (ALE ``Pong``, frameskip 1,
``repeat_action_probability`` 0, minimal action set); after every frame the agent paddle, CPU
paddle and ball positions and both scores are read from the ALE's RAM (addresses in
``RAM``) and from the JAX state. Preprocessed frames are compared per agent step (4 frames).

``python -m envs_jax.pong.parity [num_frames] [seed]`` prints the statistics. ``ale_py`` is
imported only here.
"""

from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.pong import game as G
from envs_jax.pong import render as R

#: Pong RAM addresses (found by correlating RAM bytes with the objects on the screen).
RAM = {
    "ball_x": 49,
    "ball_y": 54,
    "paddle_y": 51,
    "cpu_y": 50,
    "agent_score": 14,
    "cpu_score": 13,
    "serve_timer": 11,
    "ball_dy": 56,  # signed byte, + = down
    "ball_dx": 58,  # signed byte, + = towards the CPU (left): dx = -RAM[58]
    "controller": 60,
    "fire": 64,  # 0 while the fire button is held, 192 otherwise
}
FIELDS = ("paddle_y", "cpu_y", "ball_x", "ball_y", "agent_score", "cpu_score")


def random_actions(num_frames: int, seed: int, hold: int = 4) -> np.ndarray:
    """Per-frame actions: a uniform random action held for ``hold`` frames (frame skip)."""
    rng = np.random.default_rng(seed)
    return np.repeat(rng.integers(0, G.NUM_ACTIONS, -(-num_frames // hold)), hold)[:num_frames]


def ale_trace(actions: np.ndarray) -> tuple[dict, np.ndarray]:
    """Play ``actions`` in ale_py; ``({field: [T] int}, grey frames [T, 210, 160] uint8)``."""
    import ale_py
    import gymnasium

    gymnasium.register_envs(ale_py)
    env = gymnasium.make(
        "ALE/Pong-v5", frameskip=1, repeat_action_probability=0.0, full_action_space=False
    )
    env.reset(seed=0)
    ale = env.unwrapped.ale
    rams, greys = [], []
    for a in actions:
        env.step(int(a))
        rams.append(ale.getRAM().astype(np.int64))
        greys.append(ale.getScreenGrayscale().copy())
    env.close()
    rams = np.array(rams)
    out = {f: rams[:, RAM[f]] for f in (*FIELDS, "serve_timer")}
    signed = lambda v: np.where(v > 127, v - 256, v)  # noqa: E731
    out["ball_dy"] = signed(rams[:, RAM["ball_dy"]])
    out["ball_dx"] = -signed(rams[:, RAM["ball_dx"]])
    out["fire"] = rams[:, RAM["fire"]] == 0
    out["in_play"] = rams[:, RAM["ball_y"]] > 0
    return out, np.array(greys, np.uint8)


def jax_trace(actions: np.ndarray, params=None) -> tuple[dict, np.ndarray]:
    """Play ``actions`` in the JAX game; same layout as :func:`ale_trace`."""
    from envs_jax.pong.env import Pong

    params = Pong().default_params() if params is None else params

    def body(g, xs):
        key, a = xs
        g, _ = G.frame_step(key, g, a, params)
        return g, (g, R.render_grey(g))

    keys = jax.random.split(jax.random.key(0), len(actions))
    run = jax.jit(lambda k, a: jax.lax.scan(body, G.initial_game(params.serve_delay), (k, a))[1])
    games, greys = run(keys, jnp.asarray(actions, jnp.int32))
    out = {f: np.asarray(getattr(games, f)).astype(np.int64) for f in FIELDS}
    out["in_play"] = np.asarray(games.in_play)
    return out, np.asarray(greys)


def preprocessed(greys: np.ndarray, skip: int = 4) -> np.ndarray:
    """``[T//skip, 84, 84]``: max of the last two frames of each skip, area-resized."""
    n = len(greys) // skip
    g = greys[: n * skip].reshape(n, skip, *greys.shape[1:])
    return np.asarray(jax.vmap(R.preprocess)(jnp.asarray(g[:, -2]), jnp.asarray(g[:, -1])))


def compare(actions: np.ndarray, params=None) -> dict:
    """Per-field error statistics of the JAX game against ale_py on the same actions.

    Returns:
        ``{field: {"mean_abs", "max_abs", "exact"}}`` over the frames where both games have
        a ball in play (paddle and score fields over all frames), plus ``"frames"`` (mean
        absolute grey-level difference and fraction of equal pixels of the preprocessed
        84x84 frames), ``"in_play_agree"`` and ``"num_frames"``.
    """
    ale, ale_grey = ale_trace(actions)
    jx, jx_grey = jax_trace(actions, params)
    both = ale["in_play"] & jx["in_play"]
    stats = {}
    for f in FIELDS:
        mask = both if f in ("cpu_y", "ball_x", "ball_y") else np.ones_like(both)
        err = np.abs(ale[f] - jx[f])[mask] if mask.any() else np.zeros(1)
        stats[f] = {
            "mean_abs": float(err.mean()),
            "max_abs": float(err.max()),
            "exact": float((err == 0).mean()),
        }
    pa, pj = preprocessed(ale_grey).astype(np.int64), preprocessed(jx_grey).astype(np.int64)
    diff = np.abs(pa - pj)
    stats["frames"] = {"mean_abs": float(diff.mean()), "equal": float((diff == 0).mean())}
    stats["in_play_agree"] = float((ale["in_play"] == jx["in_play"]).mean())
    stats["num_frames"] = len(actions)
    return stats


def one_step(actions: np.ndarray, params=None) -> dict:
    """Rules alone: from the ALE's RAM state of every frame, one JAX frame vs the ALE's next.

    The JAX game is set to the ALE's positions, velocities, scores and frame count (its paddle
    controller to the ALE's paddle), stepped once with the same action, and its ball and CPU
    paddle compared with the ALE's next RAM. Frames where a ball is served or a point is
    scored in either game are left out (the serve timer and the ALE's one-frame delay of the
    point are not set from RAM).

    Returns:
        ``{"ball": fraction of frames with the next ball position exact, "cpu_y": the same for
        the CPU paddle, "num_frames": frames compared}``.
    """
    from envs_jax.pong.env import Pong

    params = Pong().default_params() if params is None else params
    ale, _ = ale_trace(actions)
    n = len(actions) - 1
    i32 = lambda k: jnp.asarray(ale[k][:n], jnp.int32)  # noqa: E731
    games = G.PongGame(
        frame=jnp.arange(1, n + 1, dtype=jnp.int32),
        knob=jnp.asarray(ale["paddle_y"][:n], jnp.float32),
        filt=jnp.asarray(ale["paddle_y"][:n], jnp.float32),
        paddle_y=i32("paddle_y"),
        cpu_y=i32("cpu_y"),
        ball_x=i32("ball_x"),
        ball_y=i32("ball_y"),
        ball_dx=i32("ball_dx"),
        ball_dy=i32("ball_dy"),
        in_play=jnp.asarray(ale["in_play"][:n]),
        serve_timer=jnp.full((n,), 100, jnp.int32),
        serve_dx=jnp.ones((n,), jnp.int32),
        serve_dy=jnp.ones((n,), jnp.int32),
        agent_score=i32("agent_score"),
        cpu_score=i32("cpu_score"),
        fire=jnp.asarray(ale["fire"][:n]),
    )
    keys = jax.random.split(jax.random.key(0), n)
    step = jax.jit(jax.vmap(lambda k, g, a: G.frame_step(k, g, a, params)[0]))
    nxt = step(keys, games, jnp.asarray(actions[1 : n + 1], jnp.int32))
    keep = ale["in_play"][:n] & ale["in_play"][1 : n + 1] & np.asarray(nxt.in_play)
    ball = (np.asarray(nxt.ball_x) == ale["ball_x"][1:]) & (
        np.asarray(nxt.ball_y) == ale["ball_y"][1:]
    )
    cpu = np.asarray(nxt.cpu_y) == ale["cpu_y"][1:]
    return {
        "ball": float(ball[keep].mean()),
        "cpu_y": float(cpu[keep].mean()),
        "num_frames": int(keep.sum()),
    }


def main(argv: list[str]) -> None:
    num_frames = int(argv[0]) if argv else 400
    seed = int(argv[1]) if len(argv) > 1 else 0
    actions = random_actions(num_frames, seed)
    for k, v in compare(actions).items():
        print(k, v)
    print("one_step", one_step(actions))


if __name__ == "__main__":
    main(sys.argv[1:])
