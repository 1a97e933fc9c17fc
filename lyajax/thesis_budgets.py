"""Env-step budgets per seed of the thesis (§5-1, "the maximum global steps is ..."), by task.

The thesis gives one budget per environment, whatever the algorithm (§5-1-1 to §5-1-8):

=============  ======  ==========================================
task           steps   env names
=============  ======  ==========================================
CartPole       6e5     ``cartpole-cost``, ``cartpole-safe``, ...
Point-Circle   1e6     ``point-circle``
Ant            1e6     ``ant-safe``, ``ant-cost``, ``ant-safe-fast``
HalfCheetah    1e7     ``halfcheetah-safe``, ``halfcheetah-cost``, ...
Pong           2e7     ``pong``, ``pong-safe``
FetchReach     3e5     ``fetch-reach``, ``fetch-reach-fingers``
Car            1e6     ``car``
Quadrotor      1e7     ``quadrotor-cost``, ``quadrotor-safe``
=============  ======  ==========================================

A name's task is the part before its first ``-`` (so ``car`` and ``cartpole-*`` differ).
Envs the thesis does not have (``brax:`` envs, user envs) have no thesis budget: their loop
keeps its config class's own ``total_steps``.
"""

from __future__ import annotations

#: Env steps per seed, keyed by the task part of an env name (module docstring).
THESIS_STEPS: dict[str, int] = {
    "cartpole": 600_000,
    "point": 1_000_000,
    "ant": 1_000_000,
    "halfcheetah": 10_000_000,
    "pong": 20_000_000,
    "fetch": 300_000,
    "car": 1_000_000,
    "quadrotor": 10_000_000,
}


def thesis_steps(env_name: str) -> int | None:
    """The thesis's env-step budget per seed for ``env_name``, ``None`` if it has none."""
    return THESIS_STEPS.get(env_name.split("-", 1)[0])
