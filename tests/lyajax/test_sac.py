"""SAC: hand-computed targets and losses, target stop-gradients, constant-cost probes."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_off_policy import ConstCostEnv

from lyajax import metrics as M
from lyajax.agents import common as C
from lyajax.agents import sac
from lyajax.losses import sac as S
from lyajax.train.off_policy import OffPolicyConfig, make_train
from lyajax.types import OffPolicyBatch, Transition


def test_soft_q_targets_hand_computed():
    sig, term = jnp.array([1.0, 2.0]), jnp.array([0.0, 1.0])
    q = jnp.array([[3.0, 5.0], [7.0, 1.0]])
    logp = jnp.array([-1.0, -2.0])
    cost = S.soft_q_target(sig, term, q, logp, 0.5, 0.9, "cost")
    np.testing.assert_allclose(cost, [1.0 + 0.9 * (5.0 + 0.5 * -1.0), 2.0], rtol=1e-6)
    rew = S.soft_q_target(sig, term, q, logp, 0.5, 0.9, "reward")
    np.testing.assert_allclose(rew, [1.0 + 0.9 * (3.0 - 0.5 * -1.0), 2.0], rtol=1e-6)


def test_sac_losses_hand_computed():
    q = jnp.array([[3.0, 5.0], [7.0, 1.0]])
    logp = jnp.array([-1.0, -2.0])
    assert float(S.actor_loss(logp, q, 0.5, "cost")) == pytest.approx(
        np.mean([0.5 * -1 + 5, 0.5 * -2 + 7])
    )
    assert float(S.actor_loss(logp, q, 0.5, "reward")) == pytest.approx(
        np.mean([0.5 * -1 - 3, 0.5 * -2 - 1])
    )
    target = jnp.array([4.0, 0.0])
    expected = 0.5 * np.mean([1.0, 49.0]) + 0.5 * np.mean([1.0, 1.0])
    assert float(S.critic_loss(q, target)) == pytest.approx(expected)


def _agent_and_batch(objective):
    agent = sac.make(2, 1, sac.Config(objective=objective, hidden=(8,), target_entropy=-1.0))
    st = agent.init(jax.random.key(0))
    tr = Transition(
        obs=jnp.ones((4, 2)), action=jnp.zeros((4, 1)), reward=jnp.ones(4), cost=jnp.ones(4),
        safety_cost=jnp.zeros(4), next_obs=jnp.ones((4, 2)) * 0.5, terminated=jnp.zeros(4),
        truncated=jnp.zeros(4),
    )  # fmt: skip
    return agent, st, OffPolicyBatch(tr, tr, jnp.array(False))


@pytest.mark.parametrize("objective", ["cost", "reward"])
def test_zero_gradient_through_targets(objective):
    agent, st, batch = _agent_and_batch(objective)

    def critic_loss(tgt_actor, tgt_critic, critic):
        s = st._replace(target_actor=tgt_actor, target_critic=tgt_critic, critic=critic)
        return agent.update(jax.random.key(1), s, batch, 1.0)[1][M.CRITIC_LOSS]

    g = jax.grad(critic_loss, argnums=(0, 1, 2))(st.target_actor, st.target_critic, st.critic)
    assert all(float(jnp.abs(x).max()) == 0.0 for x in jax.tree.leaves(g[:2]))
    assert max(float(jnp.abs(x).max()) for x in jax.tree.leaves(g[2])) > 0.0


def test_targets_follow_polyak():
    agent, st, batch = _agent_and_batch("cost")
    new, _ = agent.update(jax.random.key(1), st, batch, 1.0)
    tau = float(st.hparams.tau)
    for t0, on, t1 in zip(*(jax.tree.leaves(x) for x in (st.target_critic, new.critic,
                                                           new.target_critic))):  # fmt: skip
        np.testing.assert_allclose(t1, (1 - tau) * t0 + tau * on, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("objective, sign", [("cost", 1.0), ("reward", -1.0)])
def test_probe_constant_cost(objective, sign):
    """Constant cost 2 (reward -2), gamma 0.5, alpha ~ 0 fixed: Q -> +-2 / (1 - 0.5)."""
    cfg = sac.Config(
        objective=objective, hidden=(16,), gamma=0.5, lr_critic=1e-2, tau=0.1, lr_alpha=0.0,
        alpha_init=1e-6, target_entropy=-1.0,
    )  # fmt: skip
    oc = OffPolicyConfig(
        num_envs=2, total_steps=1200, steps_per_iter=20, grad_steps_per_iter=20, batch_size=32,
        buffer_size=200, warmup_steps=20, eval_every=1200, eval_episodes=1, lr_decay=False,
    )  # fmt: skip
    carry, _ = jax.jit(make_train(ConstCostEnv(cost=2.0), (), sac.make(2, 1, cfg), oc).train)(
        jax.random.key(0)
    )
    acts = jnp.linspace(-1, 1, 5)[:, None]
    q = jax.vmap(lambda a: C.q_apply(carry.agent.critic, jnp.zeros(2), a, "relu"))(acts)
    np.testing.assert_allclose(np.asarray(q), sign * 4.0, rtol=0.05)


def test_default_configs():
    assert sac.default_config("cartpole-cost").objective == "cost"
    assert sac.default_config("cartpole-safe").objective == "reward"
    code = sac.default_config("cartpole-cost", source="code")
    assert code.lr_actor == 1e-4 and code.gamma == 0.995
    with pytest.raises(ValueError, match=r"sac\.Config\.gamma = 1.0 .*\[0, 1\)"):
        sac.Config(gamma=1.0)
    with pytest.raises(ValueError, match=r"sac\.Config\.lr_critic = -1"):
        sac.Config(lr_critic=-1)


@pytest.mark.parametrize(
    "env_name, objective",
    [("cartpole-cost", "cost"), ("car", "cost"), ("cartpole-safe", "reward"),
     ("cartpole-safe-eq52", "reward"), ("point-circle", "reward"), ("ant-safe-fast", "reward")],
)  # fmt: skip
def test_default_objective_follows_the_task_kind(env_name, objective):
    from lyajax.agents import ddpg, lddpg

    assert sac.default_config(env_name).objective == objective
    assert ddpg.default_config(env_name).objective == objective
    assert lddpg.default_config(env_name).objective == objective
