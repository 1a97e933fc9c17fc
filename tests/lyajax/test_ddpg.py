"""DDPG and LDDPG (thesis Algorithm 1): hand-computed losses, projected lambda, probes, smoke."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import algos
from lyajax import metrics as M
from lyajax.agents import common as C
from lyajax.agents import ddpg, lddpg
from lyajax.types import OffPolicyBatch, Transition

OBS, ACT = 3, 1
TINY = dict(activation="relu", actor_hidden=(8,), critic_hidden=(1,), lyapunov_hidden=(1,))


#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``lsetup``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_ddpg")


def transitions(key, n, constant=None):
    """Random transitions, obs[0] > 0; ``constant`` sets reward and safety cost."""
    k = jax.random.split(key, 6)
    sig = (lambda kk: jax.random.uniform(kk, (n,))) if constant is None else None
    return Transition(
        obs=jax.random.uniform(k[0], (n, OBS), minval=0.1, maxval=2.0),
        action=jax.random.uniform(k[3], (n, ACT), minval=-1, maxval=1),
        reward=sig(k[4]) if sig else jnp.full((n,), constant),
        cost=jnp.zeros((n,)),
        safety_cost=sig(k[2]) if sig else jnp.full((n,), constant),
        next_obs=jax.random.uniform(k[1], (n, OBS), minval=0.1, maxval=2.0),
        terminated=(jax.random.uniform(k[5], (n,)) < 0.3).astype(jnp.float32),
        truncated=jnp.zeros((n,)),
    )


def relu_s0(stacked=False):
    """Params with f(s, a) = relu(s_0); ``stacked`` adds the Q ensemble axis (of 1)."""
    w1 = jnp.zeros((OBS + ACT, 1)).at[0, 0].set(1.0)
    p = [{"w": w1, "b": jnp.zeros((1,))}, {"w": jnp.ones((1, 1)), "b": jnp.zeros((1,))}]
    return jax.tree.map(lambda x: x[None], p) if stacked else p


@pytest.fixture(scope="module")
def lsetup():
    cfg = lddpg.Config(**TINY)
    agent = lddpg.make(OBS, ACT, cfg)
    st = agent.init(jax.random.key(0))
    st = st._replace(critic=relu_s0(True), target_critic=relu_s0(True), lyapunov=relu_s0(),
                     target_lyapunov=relu_s0())  # fmt: skip
    main, edge = transitions(jax.random.key(1), 16), transitions(jax.random.key(2), 8)
    loss_fn = jax.jit(lambda p, s, b: lddpg.losses(cfg, p, s, b))
    return cfg, agent, st, main, edge, loss_fn, jax.jit(agent.update)


def test_lddpg_losses_are_hand_computed(lsetup):
    cfg, _, st, main, edge, loss_fn, _ = lsetup
    p = lddpg.params_of(st)
    _, on = loss_fn(p, st, OffPolicyBatch(main, edge, jnp.asarray(True)))
    _, off = loss_fn(p, st, OffPolicyBatch(main, edge, jnp.asarray(False)))
    m, e = jax.tree.map(np.asarray, main), jax.tree.map(np.asarray, edge)
    # Q = L = relu(s_0): targets r + gamma (1 - d) s'_0 and b + gamma (1 - d) s'_0
    for signal, name in ((m.reward, M.CRITIC_LOSS), (m.safety_cost, M.LYAPUNOV_LOSS)):
        target = signal + cfg.gamma * (1 - m.terminated) * m.next_obs[:, 0]
        np.testing.assert_allclose(on[name], 0.5 * np.mean((m.obs[:, 0] - target) ** 2), rtol=1e-5)
    delta = np.mean(e.next_obs[:, 0] - e.obs[:, 0] + cfg.alpha3 * e.safety_cost)
    np.testing.assert_allclose(on[M.LYAPUNOV_DELTA], delta, rtol=1e-5)
    # actor: -mean Q(s, mu(s)) (reward objective) + lambda Delta, lambda0 = 1, edge-gated
    np.testing.assert_allclose(off[M.ACTOR_LOSS], -np.mean(m.obs[:, 0]), rtol=1e-5)
    np.testing.assert_allclose(on[M.ACTOR_LOSS] - off[M.ACTOR_LOSS], delta, rtol=1e-4)
    assert float(off[M.LAGRANGE_MULTIPLIER]) == 0.0


def test_lddpg_lambda_projected_step_never_negative(lsetup):
    cfg, agent, st, main, edge, _, upd = lsetup
    up = edge._replace(next_obs=edge.next_obs.at[:, 0].set(edge.obs[:, 0] + 1.0))
    down = edge._replace(next_obs=edge.next_obs.at[:, 0].set(0.0), safety_cost=edge.reward * 0)
    # not ready: lambda unchanged
    st1, _ = upd(jax.random.key(0), st, OffPolicyBatch(main, up, jnp.asarray(False)))
    assert float(st1.lagrange) == float(st.lagrange)
    # ready, Delta > 0: lambda <- lambda + lr * Delta exactly
    st2, aux = upd(jax.random.key(0), st, OffPolicyBatch(main, up, jnp.asarray(True)))
    expected = float(st.lagrange) + cfg.lr_lagrange * float(aux[M.LYAPUNOV_DELTA])
    np.testing.assert_allclose(float(st2.lagrange), expected, rtol=1e-6)
    # start near 0 with Delta < 0 (L(s') = 0 < L(s)): clipped at 0, never below
    hp = cfg.hparams()._replace(lagrange_init=jnp.float32(1e-4))
    s = agent.init(jax.random.key(1), hp)._replace(lyapunov=relu_s0(), target_lyapunov=relu_s0())
    lams = []
    for i in range(5):
        s, aux = upd(jax.random.key(i), s, OffPolicyBatch(main, down, jnp.asarray(True)))
        assert float(aux[M.LYAPUNOV_DELTA]) < 0
        lams.append(float(s.lagrange))
    assert lams[0] == 0.0 and min(lams) == 0.0


def test_lddpg_gradients_stop_at_targets(lsetup):
    cfg, _, st, main, edge, _, _ = lsetup
    b = OffPolicyBatch(main, edge, jnp.asarray(True))

    @jax.jit
    def grads(targets):
        def total(t):
            s = st._replace(target_actor=t[0], target_critic=t[1], target_lyapunov=t[2])
            return lddpg.losses(cfg, lddpg.params_of(st), s, b)[0]

        return jax.grad(total)(targets)

    g = grads((st.target_actor, st.target_critic, st.target_lyapunov))
    assert all(float(jnp.abs(x).max()) == 0.0 for x in jax.tree.leaves(g))


def test_ddpg_act_and_cost_objective():
    cfg = ddpg.Config(objective="cost", activation="relu", actor_hidden=(8,), critic_hidden=(1,))
    agent = ddpg.make(OBS, ACT, cfg)
    st = agent.init(jax.random.key(0))._replace(critic=relu_s0(True), target_critic=relu_s0(True))
    obs = jnp.array([0.5, -0.2, 0.1])
    mu, _ = agent.act(jax.random.key(1), st, obs, deterministic=True)
    big = agent.init(jax.random.key(0), cfg.hparams()._replace(noise_std=jnp.float32(10.0)))
    noisy = jax.vmap(lambda k: agent.act(k, big, obs)[0])(jax.random.split(jax.random.key(2), 64))
    assert mu.shape == (ACT,) and float(jnp.abs(mu).max()) <= 1.0
    assert float(jnp.abs(noisy).max()) <= 1.0 and float(noisy.std()) > 0.1
    zero = agent.init(jax.random.key(0), cfg.hparams()._replace(noise_std=jnp.float32(0.0)))
    np.testing.assert_allclose(agent.act(jax.random.key(3), zero, obs)[0], mu, rtol=1e-6)
    main = transitions(jax.random.key(4), 16)
    m = jax.tree.map(np.asarray, main)
    _, aux = ddpg.losses(cfg, ddpg.params_of(st), st, OffPolicyBatch(main, main, False))
    target = m.cost + cfg.gamma * (1 - m.terminated) * m.next_obs[:, 0]  # cost objective: c
    np.testing.assert_allclose(aux[M.CRITIC_LOSS], 0.5 * np.mean((m.obs[:, 0] - target) ** 2),
                               rtol=1e-5)  # fmt: skip
    np.testing.assert_allclose(aux[M.ACTOR_LOSS], np.mean(m.obs[:, 0]), rtol=1e-5)  # +mean Q


@pytest.mark.parametrize("algo", ["ddpg", "lddpg"])
def test_probe_constant_signal_gives_value_over_one_minus_gamma(algo):
    """Constant r (DDPG Q) / constant b (LDDPG L_c), no terminals: value c / (1 - gamma)."""
    c, gamma = 0.4, 0.5
    mod = ddpg if algo == "ddpg" else lddpg
    kw = dict(objective="reward", gamma=gamma, tau=0.05, lr_actor=0.0, lr_critic=3e-3,
              activation="relu", actor_hidden=(8,), critic_hidden=(32, 32))  # fmt: skip
    if algo == "lddpg":
        kw.update(lr_lyapunov=3e-3, lyapunov_hidden=(32, 32))
    agent = mod.make(OBS, ACT, mod.Config(**kw))
    data = transitions(jax.random.key(7), 64, constant=c)
    data = data._replace(terminated=jnp.zeros((64,)), next_obs=jnp.roll(data.obs, 1, axis=0))
    b = OffPolicyBatch(data, data, jnp.asarray(False))

    @jax.jit
    def run(key):
        st = agent.init(key)
        st, _ = jax.lax.scan(lambda s, k: agent.update(k, s, b), st, jax.random.split(key, 1500))
        if algo == "ddpg":
            return C.batched(C.q_apply, "relu")(st.critic, data.obs, data.action)[:, 0]
        return C.batched(C.lyapunov_apply, "relu", "linear")(st.lyapunov, data.obs, data.action)

    np.testing.assert_allclose(run(jax.random.key(8)), c / (1 - gamma), rtol=0.05)


def test_lddpg_trains_through_the_trainer_with_finite_metrics():
    """Smoke: LDDPG (edge buffer, lambda gating) through make_train on cartpole-safe."""
    from envs_jax import registry
    from lyajax.train.off_policy import OffPolicyConfig, make_train

    env, params = registry.make("cartpole-safe")
    cfg = dataclasses.replace(lddpg.default_config("cartpole-safe"), actor_hidden=(16,),
                              critic_hidden=(16,), lyapunov_hidden=(16,))  # fmt: skip
    agent = lddpg.make(env.obs_size, env.action_size, cfg)
    tc = OffPolicyConfig(total_steps=1200, eval_every=600, steps_per_iter=100,
                         grad_steps_per_iter=10, batch_size=32, warmup_steps=200,
                         eval_episodes=2, edge_buffer_size=2000, edge_batch_size=32,
                         edge_min_size=8)  # fmt: skip
    _, metrics = jax.jit(make_train(env, params, agent, tc).train)(jax.random.key(0))
    for k, v in metrics.items():
        assert np.all(np.isfinite(np.asarray(v))), k
    assert metrics[M.LYAPUNOV_LOSS].shape == (2,)
    assert float(metrics[M.EDGE_BUFFER_SIZE][-1]) > 8  # the edge set was reached ...
    assert float(metrics[M.LAGRANGE_MULTIPLIER][-1]) >= 0.0  # ... and lambda stayed >= 0


def test_config_validation():
    with pytest.raises(ValueError, match=r"ddpg\.Config\.noise_std = -0.1"):
        ddpg.Config(noise_std=-0.1)
    with pytest.raises(ValueError, match=r"ddpg\.Config\.objective = 'x'"):
        ddpg.Config(objective="x")
    with pytest.raises(ValueError, match=r"lddpg\.Config\.lagrange_max = 0"):
        lddpg.Config(lagrange_max=0.0)
    with pytest.raises(ValueError, match=r"lddpg\.Config\.lr_lagrange = 2"):
        lddpg.Config(lr_lagrange=2.0)
    assert ddpg.default_config("cartpole-safe").objective == "reward"
    assert ddpg.default_config("cartpole-cost", source="han").noise_std == 1.0
    assert algos.loop_config("lddpg", "cartpole-safe").edge_buffer_size > 0
