"""Env-dependent loop defaults: parallel envs per seed on costly envs (DESIGN.md §8).

:func:`lyajax.algos.loop_config` builds every algorithm's loop config here, so that
``lyajax train`` on an MJX task collects from several envs per seed while keeping what the
thesis fixes per update. Everything else (classic envs) keeps the thesis-exact single env.

Off-policy (:data:`OFF_POLICY_ENVS` = 20): the iteration stays k = 100 env steps and m
gradient steps on minibatches of 256, so the update-to-data ratio m / k, the batch size,
warm-up, buffer size and evaluation period (all counted in env steps summed over envs) are
the thesis's; only who takes the 100 steps changes: 20 envs x 5 steps instead of 1 x 100.
Why 20: an iteration's time is ``100 / N`` sequential (latency-bound) env steps, m = 50
sequential gradient steps, and its share of the evaluation (10 episodes x 200 steps every
2000 env steps: 10 sequential env steps per iteration, whatever N). Estimated from the
single-env LSAC rate on ``halfcheetah-safe-fast`` (417 env steps/s per seed, one H100/H200,
December 2026: ~1.8 ms per env step beside ~0.8 ms per gradient step), N = 20 gives
(5 + 10) x 1.8 + 40 = 67 ms per iteration, ~3.6x the single env's 240 ms, against ~3.2x at
N = 10 and ~4.0x at N = 100 (the evaluation and the gradient steps are then what is left),
while the 1000 warm-up steps still reach 50 steps (a quarter of an episode) into every
env's first episode. N must divide k = 100.

On-policy (:data:`ON_POLICY_ENVS` = 32, T = 64): T x N = 2048 transitions per update as in
the thesis / baselines PPO2 (one env x 2048), with the agent's minibatch count (so minibatch
size 64), epochs, gamma and GAE lambda unchanged. Why 32 x 64: the iteration is T
sequential env steps plus epochs x minibatches (320) sequential SGD steps; at T = 64 the
env part is ~64 steps against 320 SGD steps (about 93 % of the N = 64, T = 32 rate, itself
~5x the single env on an H200, December 2026), and GAE's bootstrap at the unroll cut
weighs (gamma lambda)^T = 0.02 at the fragment's start instead of 0.14 at T = 32.

Pixel envs (``pong``, ``pong-safe``; :data:`ATARI_LOOP`): the original code's Atari loop
(notes §1.6: 128 steps per env and update, as many envs as CPUs, 2e7 env steps) with 8
envs, so 1024 transitions per update (the budget, 2e7 env steps per seed, is the thesis's:
:mod:`lyajax.thesis_budgets`), and an
evaluation of 8 episodes every 409 600 env steps (400 updates). Fields set by the table or
the user win.

The thesis-exact loop is one option away: ``--set num_envs=1`` (off-policy) or
``--set num_envs=1 --set unroll_length=2048`` (on-policy).
"""

from __future__ import annotations

from typing import Any

from lyajax.train.off_policy import OffPolicyConfig
from lyajax.train.on_policy import OnPolicyConfig

#: Parallel envs per seed of the off-policy loop on costly envs (module docstring).
OFF_POLICY_ENVS = 20
#: Parallel envs per seed and unroll length of the on-policy loop on costly envs.
ON_POLICY_ENVS = 32
ON_POLICY_UNROLL = 64
#: The on-policy loop on pixel envs (module docstring).
ATARI_LOOP = {
    "num_envs": 8, "unroll_length": 128, "eval_every": 409_600, "eval_episodes": 8,
}  # fmt: skip


def off_policy_config(costly: bool, **fields: Any) -> OffPolicyConfig:
    """An ``OffPolicyConfig`` with ``fields``, plus N parallel envs if ``costly`` (an MJX
    task or a brax env). ``fields`` win over the parallel default (an explicit
    ``num_envs`` is kept)."""
    base = {"num_envs": OFF_POLICY_ENVS} if costly else {}
    return OffPolicyConfig(**(base | fields))


def on_policy_config(costly: bool, pixels: bool = False, **fields: Any) -> OnPolicyConfig:
    """An ``OnPolicyConfig`` with ``fields``, plus N envs x T steps if ``costly``, or the
    Atari loop :data:`ATARI_LOOP` if ``pixels`` (a pixel env such as ``pong``)."""
    base = {"num_envs": ON_POLICY_ENVS, "unroll_length": ON_POLICY_UNROLL} if costly else {}
    return OnPolicyConfig(**(base | (ATARI_LOOP if pixels else {}) | fields))
