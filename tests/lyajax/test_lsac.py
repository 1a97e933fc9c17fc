"""LSAC (thesis Algorithm 3, eq. 4-3): hand-computed losses, edge gating, stop-gradients, probe.

Hand-computed cases use a Lyapunov critic whose parameters are set so that
``L_c(s, a) = relu(s_0)`` (one hidden relu unit reading obs[0], linear head), which makes
the Lyapunov difference of eq. (4-3) a plain function of the observations.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import algos
from lyajax import metrics as M
from lyajax.agents import lsac
from lyajax.types import OffPolicyBatch
from tests.lyajax.fakes import ACT, OBS, relu_s0_critic, transitions

TINY = dict(activation="relu", actor_hidden=(8,), critic_hidden=(8,), safety_hidden=(1,))


#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``setup``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_lsac")


@pytest.fixture(scope="module")
def setup():
    cfg = lsac.Config(**TINY)
    agent = lsac.make(OBS, ACT, cfg)
    st = agent.init(jax.random.key(0))
    st = st._replace(safety_critic=relu_s0_critic(), target_safety_critic=relu_s0_critic())
    main = transitions(jax.random.key(1), 16)
    edge = transitions(jax.random.key(2), 8)
    loss_fn = jax.jit(lambda p, s, k, b: lsac.losses(cfg, p, s, k, b))
    return cfg, agent, st, main, edge, loss_fn


@pytest.fixture(scope="module")
def upd(setup):
    return jax.jit(setup[1].update)


def batch(main, edge, ready):
    return OffPolicyBatch(main, edge, jnp.asarray(ready))


def test_lyapunov_term_is_hand_computed_on_edge_data_only(setup):
    cfg, _, st, main, edge, loss_fn = setup
    key = jax.random.key(3)
    p = lsac.params_of(st)
    _, on = loss_fn(p, st, key, batch(main, edge, True))
    _, off = loss_fn(p, st, key, batch(main, edge, False))
    e = jax.tree.map(np.asarray, edge)
    delta = np.mean(e.next_obs[:, 0] - e.obs[:, 0] + cfg.alpha3 * e.safety_cost)
    np.testing.assert_allclose(on[M.LYAPUNOV_DELTA], delta, rtol=1e-5)
    # lambda0 = 1: the actor loss gains exactly lambda * Delta once D_c is ready ...
    np.testing.assert_allclose(on[M.ACTOR_LOSS] - off[M.ACTOR_LOSS], delta, rtol=1e-4)
    np.testing.assert_allclose(on[M.LAGRANGE_MULTIPLIER], 1.0, rtol=1e-6)
    np.testing.assert_allclose(on[M.LAGRANGE_LOSS], 0.0, atol=1e-6)  # log(1) * Delta
    # ... and is zero before (lambda held at 0)
    assert float(off[M.LAGRANGE_MULTIPLIER]) == 0.0
    assert float(off[M.LAGRANGE_LOSS]) == 0.0
    # the main batch's safety costs never enter Delta or the actor's Lyapunov term
    main2 = main._replace(safety_cost=main.safety_cost + 100.0, next_obs=main.next_obs * 3.0)
    _, on2 = loss_fn(p, st, key, batch(main2, edge, True))
    _, off2 = loss_fn(p, st, key, batch(main2, edge, False))
    np.testing.assert_allclose(on2[M.LYAPUNOV_DELTA], delta, rtol=1e-5)
    np.testing.assert_allclose(on2[M.ACTOR_LOSS] - off2[M.ACTOR_LOSS], delta, rtol=1e-4)


def test_lyapunov_critic_loss_is_the_discounted_safety_cost_target(setup):
    cfg, _, st, main, edge, loss_fn = setup
    _, aux = loss_fn(lsac.params_of(st), st, jax.random.key(4), batch(main, edge, False))
    m = jax.tree.map(np.asarray, main)
    target = m.safety_cost + cfg.gamma * (1 - m.terminated) * m.next_obs[:, 0]
    expected = 0.5 * np.mean((m.obs[:, 0] - target) ** 2)
    np.testing.assert_allclose(aux[M.LYAPUNOV_LOSS], expected, rtol=1e-5)


def test_cost_lyapunov_regresses_on_b():
    cfg = lsac.Config(lyapunov="cost", alpha3=0.5, **TINY)
    st = lsac.make(OBS, ACT, cfg).init(jax.random.key(0))
    st = st._replace(safety_critic=relu_s0_critic())
    main, edge = transitions(jax.random.key(1), 16), transitions(jax.random.key(2), 8)
    loss_fn = jax.jit(lambda p, s, k, b: lsac.losses(cfg, p, s, k, b))
    _, aux = loss_fn(lsac.params_of(st), st, jax.random.key(3), batch(main, edge, True))
    m = jax.tree.map(np.asarray, main)
    expected = 0.5 * np.mean((m.obs[:, 0] - m.safety_cost) ** 2)
    np.testing.assert_allclose(aux[M.LYAPUNOV_LOSS], expected, rtol=1e-5)


def test_lambda_not_updated_before_edge_ready_then_rises_when_delta_positive(setup, upd):
    _, agent, st, main, edge, _ = setup
    # Delta > 0: next obs[0] larger than obs[0] on the edge batch
    edge_up = edge._replace(next_obs=edge.next_obs.at[:, 0].set(edge.obs[:, 0] + 1.0))
    st_off, aux_off = upd(jax.random.key(5), st, batch(main, edge_up, False))
    assert float(st_off.log_lagrange) == float(st.log_lagrange)
    for a, b in zip(jax.tree.leaves(st_off.opt_lagrange), jax.tree.leaves(st.opt_lagrange)):
        np.testing.assert_array_equal(a, b)
    st_on, aux_on = upd(jax.random.key(5), st, batch(main, edge_up, True))
    assert float(aux_on[M.LYAPUNOV_DELTA]) > 0
    assert float(st_on.log_lagrange) > float(st.log_lagrange)
    # the other parts moved in both cases
    assert not np.allclose(st_off.actor[0]["w"], st.actor[0]["w"])


def test_lambda_clip_has_no_windup(setup, upd):
    """200 steps against the clip, then Delta < 0: lambda leaves 50 within a few steps
    (only Adam's momentum has to turn; the code's unclipped log lambda would first have
    to integrate back over ~200 steps, notes §1.0)."""
    cfg, agent, st0, main, edge, _ = setup
    hp = cfg.hparams(ACT)._replace(lagrange_init=jnp.float32(50.0))
    st = agent.init(jax.random.key(0), hp)
    st = st._replace(safety_critic=st0.safety_critic, target_safety_critic=st0.safety_critic)
    up = edge._replace(next_obs=edge.next_obs.at[:, 0].set(edge.obs[:, 0] + 1.0))
    down = edge._replace(next_obs=edge.next_obs.at[:, 0].set(0.0), safety_cost=edge.obs[:, 0] * 0)
    for i in range(200):  # push against the upper clip
        st, _ = upd(jax.random.key(i), st, batch(main, up, True))
    np.testing.assert_allclose(np.exp(st.log_lagrange), 50.0, rtol=1e-5)
    lams = []
    for i in range(10):
        st, aux = upd(jax.random.key(1000 + i), st, batch(main, down, True))
        assert float(aux[M.LYAPUNOV_DELTA]) < 0
        lams.append(float(np.exp(st.log_lagrange)))
    assert lams[-1] < 50.0 * (1 - 2e-5), lams  # Adam steps are ~lr = 1e-4 in log lambda
    assert all(b <= a + 1e-4 for a, b in zip(lams, lams[1:]))  # monotone once Delta < 0


def test_gradients_stop_at_targets_and_reach_only_own_parameters(setup):
    cfg, _, st, main, edge, _ = setup
    key, b = jax.random.key(6), batch(main, edge, True)
    p = lsac.params_of(st)

    def metric(name, params=p, state=st):
        return lsac.losses(cfg, params, state, key, b)[1][name]

    zero = lambda tree: all(float(jnp.abs(x).max()) == 0.0 for x in jax.tree.leaves(tree))
    pairs = [("target_safety_critic", M.LYAPUNOV_LOSS), ("target_critic", M.CRITIC_LOSS)]
    pairs += [("target_actor", M.LYAPUNOV_LOSS), ("target_actor", M.CRITIC_LOSS)]
    for tgt, name in pairs:
        g = jax.grad(lambda t, n=name, f=tgt: metric(n, state=st._replace(**{f: t})))(
            getattr(st, tgt)
        )
        assert zero(g), (tgt, name)
    g_actor = jax.grad(lambda q: metric(M.ACTOR_LOSS, params=q))(p)
    assert zero(g_actor.critic) and zero(g_actor.safety_critic)  # frozen in the actor loss
    assert not zero(g_actor.actor)
    g_l = jax.grad(lambda q: metric(M.LYAPUNOV_LOSS, params=q))(p)
    assert zero(g_l.actor) and not zero(g_l.safety_critic)
    g_total = jax.grad(lambda q: lsac.losses(cfg, q, st, key, b)[0])(p)
    for a, c in zip(jax.tree.leaves(g_total.actor), jax.tree.leaves(g_actor.actor)):
        np.testing.assert_allclose(a, c, rtol=1e-5, atol=1e-7)


def test_probe_constant_safety_cost_gives_b_over_one_minus_gamma():
    """Constant b, no terminals: the value Lyapunov critic converges to b / (1 - gamma)."""
    b_const, gamma = 0.4, 0.5
    cfg = lsac.Config(gamma=gamma, tau=0.05, lr_lyapunov=3e-3, lr_actor=0.0, activation="relu",
                      actor_hidden=(16,), critic_hidden=(16,), safety_hidden=(32, 32))  # fmt: skip
    agent = lsac.make(OBS, ACT, cfg)
    data = transitions(jax.random.key(7), 64, safety_cost=b_const)
    # next states drawn from the trained states, so the bootstrap never extrapolates in s
    data = data._replace(terminated=jnp.zeros((64,)), next_obs=jnp.roll(data.obs, 1, axis=0))
    b = batch(data, data, False)

    @jax.jit
    def run(key):
        st = agent.init(key)
        st, _ = jax.lax.scan(lambda s, k: agent.update(k, s, b), st, jax.random.split(key, 1500))
        from lyajax.agents import common as C

        return C.batched(C.lyapunov_apply, "relu", "linear")(
            st.safety_critic, data.obs, data.action
        )

    values = run(jax.random.key(8))
    np.testing.assert_allclose(values, b_const / (1 - gamma), rtol=0.05)


def test_config_validation_names_field_value_and_range():
    with pytest.raises(ValueError, match=r"lsac\.Config\.alpha3 = 1.0 .*\[0, 1\)"):
        lsac.Config(lyapunov="cost", alpha3=1.0)
    with pytest.raises(ValueError, match=r"lsac\.Config\.lr_actor = -0.1"):
        lsac.Config(lr_actor=-0.1)
    with pytest.raises(ValueError, match=r"lsac\.Config\.lagrange_init = 60"):
        lsac.Config(lagrange_init=60.0)
    with pytest.raises(ValueError, match=r"lsac\.Config\.lyapunov = 'horizon'"):
        lsac.Config(lyapunov="horizon")
    with pytest.raises(ValueError, match=r"lsac\.Config\.safety_hidden"):
        lsac.Config(safety_hidden=())


def test_default_config_follows_table_5_2():
    assert lsac.default_config("cartpole-safe").target_entropy == -1.0
    assert lsac.default_config("cartpole-safe").alpha3 == 0.8
    pc = lsac.default_config("point-circle")
    assert (pc.lyapunov, pc.target_entropy, pc.alpha3) == ("cost", -2.0, 0.8)
    code = lsac.default_config("cartpole-safe", source="code")
    assert (code.lagrange_init, code.lagrange_max, code.activation) == (0.8, 80.0, "relu")
    tc = algos.loop_config("lsac", "cartpole-safe")
    assert tc.edge_buffer_size > 0 and tc.edge_min_size == 256
    hp = lsac.Config(target_entropy=None).hparams(action_size=3)
    assert float(hp.target_entropy) == -3.0
    assert dataclasses.is_dataclass(pc)
