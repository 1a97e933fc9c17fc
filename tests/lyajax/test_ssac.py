"""SSAC (thesis eq. 4-15): hand-computed constraint and safety-critic losses, lambda, probe."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import metrics as M
from lyajax.agents import lsac, ssac
from lyajax.types import OffPolicyBatch
from tests.lyajax.fakes import ACT, OBS, relu_s0_critic, transitions

TINY = dict(activation="relu", actor_hidden=(8,), critic_hidden=(8,), safety_hidden=(1,))


@pytest.fixture(scope="module")
def setup():
    cfg = ssac.Config(threshold=0.3, **TINY)
    agent = ssac.make(OBS, ACT, cfg)
    st = agent.init(jax.random.key(0))
    st = st._replace(safety_critic=relu_s0_critic(), target_safety_critic=relu_s0_critic())
    main = transitions(jax.random.key(1), 16, obs_low=0.5)
    loss_fn = jax.jit(lambda p, s, k, b: ssac.losses(cfg, p, s, k, b))
    return cfg, agent, st, OffPolicyBatch(main, main, jnp.asarray(False)), loss_fn


def test_constraint_and_safety_critic_losses_are_hand_computed(setup):
    cfg, _, st, b, loss_fn = setup
    m = jax.tree.map(np.asarray, b.main)
    p = lsac.params_of(st)
    _, aux = loss_fn(p, st, jax.random.key(2), b)
    # Q_c(s, a~) = relu(s_0) whatever a~: Delta = mean(s_0) - d_bar
    delta = np.mean(m.obs[:, 0]) - 0.3
    np.testing.assert_allclose(aux[ssac.SAFETY_VALUE], np.mean(m.obs[:, 0]), rtol=1e-5)
    np.testing.assert_allclose(aux[M.LAGRANGE_LOSS], -np.log(1.0) * delta, atol=1e-6)
    target = m.safety_cost + 0.5 * (1 - m.terminated) * m.next_obs[:, 0]  # gamma_s = 0.5
    np.testing.assert_allclose(
        aux[ssac.SAFETY_COST_LOSS], 0.5 * np.mean((m.obs[:, 0] - target) ** 2), rtol=1e-5
    )
    # lambda enters the actor loss as lambda * Delta (same key -> same samples)
    p2 = p._replace(log_lagrange=jnp.log(jnp.float32(3.0)))
    _, aux2 = loss_fn(p2, st, jax.random.key(2), b)
    np.testing.assert_allclose(aux2[M.ACTOR_LOSS] - aux[M.ACTOR_LOSS], 2.0 * delta, rtol=1e-4)
    np.testing.assert_allclose(aux2[M.LAGRANGE_LOSS], -np.log(3.0) * delta, rtol=1e-5)


def test_lambda_rises_while_constraint_violated_and_stays_in_clip(setup):
    cfg, agent, st, b, _ = setup
    upd = jax.jit(agent.update)
    lam0 = float(jnp.exp(st.log_lagrange))
    for i in range(5):
        st, aux = upd(jax.random.key(i), st, b)
        assert float(aux[ssac.SAFETY_VALUE]) > 0.3  # Delta > 0 on this data
    assert float(jnp.exp(st.log_lagrange)) > lam0
    assert float(jnp.exp(st.log_lagrange)) <= 50.0


def test_gradients_stop_at_targets(setup):
    cfg, _, st, b, _ = setup
    key = jax.random.key(3)

    @jax.jit
    def grads(target_qc, target_actor):
        s = st._replace(target_safety_critic=target_qc, target_actor=target_actor)
        return jax.grad(
            lambda tq, ta: ssac.losses(
                cfg, lsac.params_of(s), s._replace(target_safety_critic=tq, target_actor=ta),
                key, b,
            )[0],
            argnums=(0, 1),
        )(target_qc, target_actor)  # fmt: skip

    g = grads(st.target_safety_critic, st.target_actor)
    assert all(float(jnp.abs(x).max()) == 0.0 for x in jax.tree.leaves(g))


def test_probe_safety_critic_gives_b_over_one_minus_gamma_s():
    """Constant b, no terminals, gamma_s = 0.5: Q_c -> b / (1 - gamma_s) = 2 b.

    The actor is frozen (lr 0): a policy that minimises Q_c would bias the bootstrap.
    """
    b_const = 0.4
    cfg = ssac.Config(tau=0.05, lr_safety=3e-3, lr_actor=0.0, activation="relu", actor_hidden=(16,),
                      critic_hidden=(16,), safety_hidden=(32, 32))  # fmt: skip
    agent = ssac.make(OBS, ACT, cfg)
    data = transitions(jax.random.key(7), 64, safety_cost=b_const, obs_low=0.5)
    # next states drawn from the trained states, so the bootstrap never extrapolates in s
    data = data._replace(terminated=jnp.zeros((64,)), next_obs=jnp.roll(data.obs, 1, axis=0))
    batch = OffPolicyBatch(data, data, jnp.asarray(False))

    @jax.jit
    def run(key):
        st = agent.init(key)
        st, _ = jax.lax.scan(
            lambda s, k: agent.update(k, s, batch), st, jax.random.split(key, 1500)
        )
        from lyajax.agents import common as C

        return C.batched(C.lyapunov_apply, "relu", "linear")(
            st.safety_critic, data.obs, data.action
        )

    np.testing.assert_allclose(run(jax.random.key(8)), 2.0 * b_const, rtol=0.05)


def test_config_validation_and_defaults():
    with pytest.raises(ValueError, match=r"ssac\.Config\.safety_gamma = 1.0 .*\[0, 1\)"):
        ssac.Config(safety_gamma=1.0)
    with pytest.raises(ValueError, match=r"ssac\.Config\.threshold = -1"):
        ssac.Config(threshold=-1.0)
    with pytest.raises(ValueError, match=r"ssac\.Config\.lagrange_max = 0"):
        ssac.Config(lagrange_max=0.0)
    assert ssac.default_config("cartpole-safe").threshold == 0.0  # thesis §3-1
    assert ssac.default_config("cartpole-safe", source="code").threshold == 0.5
    assert ssac.default_config("point-circle").target_entropy == -2.0
