"""LAC: hand-computed losses, multiplier projection, stop-gradients, constant-cost probes."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_off_policy import ConstCostEnv

from lyajax import metrics as M
from lyajax import optim
from lyajax.agents import common as C
from lyajax.agents import lac
from lyajax.losses import lagrangian as LG
from lyajax.losses import lyapunov as LY
from lyajax.train.off_policy import OffPolicyConfig, make_train
from lyajax.types import OffPolicyBatch, Transition


def test_hand_computed_elementary_losses():
    l_next, l_sa = jnp.array([1.0, 3.0]), jnp.array([2.0, 2.0])
    cost = jnp.array([1.0, 0.0])
    delta = LY.decrease_condition(l_next, l_sa, cost, jnp.float32(0.5))
    assert float(delta) == pytest.approx(((1 - 2 + 0.5) + (3 - 2 + 0)) / 2)  # 0.25
    logp = jnp.array([-1.0, -3.0])
    actor = LY.lac_actor_loss(jnp.float32(0.8), delta, jnp.float32(0.5), logp)
    assert float(actor) == pytest.approx(0.8 * 0.25 + 0.5 * (-2.0))
    lam_loss = LG.lagrange_loss(jnp.log(0.8), delta)
    assert float(lam_loss) == pytest.approx(-math.log(0.8) * 0.25, rel=1e-6)
    t_loss = LG.temperature_loss(jnp.log(0.5), logp, jnp.float32(-1.0))
    assert float(t_loss) == pytest.approx(-math.log(0.5) * ((-1 - 1) + (-3 - 1)) / 2, rel=1e-6)
    assert float(LY.lyapunov_critic_loss(jnp.array([1.0, 3.0]), jnp.zeros(2))) == 2.5
    # gradient signs: lambda grows while Delta > 0; alpha shrinks while entropy > target
    assert float(jax.grad(LG.lagrange_loss)(jnp.log(0.8), delta)) == pytest.approx(-0.25)
    g_alpha = jax.grad(LG.temperature_loss)(jnp.log(0.5), logp, jnp.float32(-1.0))
    assert float(g_alpha) == pytest.approx(3.0)


def test_lyapunov_targets():
    c, d, nxt = jnp.array([1.0, 2.0]), jnp.array([0.0, 1.0]), jnp.array([10.0, 10.0])
    np.testing.assert_allclose(LY.lyapunov_target("value", c, d, nxt, 0.9), [10.0, 2.0])
    np.testing.assert_allclose(LY.lyapunov_target("cost", c, d, None, 0.9), c)
    h = jnp.array([5.0, 6.0])
    np.testing.assert_allclose(LY.lyapunov_target("horizon", c, d, None, 0.9, h), h)
    with pytest.raises(ValueError, match="OffPolicyConfig.horizon"):
        LY.lyapunov_target("horizon", c, d, None, 0.9, None)


def test_delta_gradient_flows_only_through_next_term():
    args = (jnp.array([1.0, 3.0]), jnp.array([2.0, 2.0]), jnp.array([1.0, 0.0]), 0.5)
    g_next, g_sa = jax.grad(LY.decrease_condition, argnums=(0, 1))(*args)
    np.testing.assert_allclose(g_next, [0.5, 0.5])
    np.testing.assert_allclose(g_sa, [0.0, 0.0])


def test_lagrange_projection_has_no_windup():
    tx, lo, hi = optim.adam(), jnp.float32(0.0), jnp.float32(1.0)

    def steps(log_lam, deltas, project):
        opt = tx.init(log_lam)
        for d in deltas:
            g = jax.grad(LG.lagrange_loss)(log_lam, jnp.float32(d))
            log_lam, opt = optim.apply(tx, opt, log_lam, g, jnp.float32(0.1))
            if project:
                log_lam = LG.project_log_multiplier(log_lam, lo, hi)
        return log_lam

    # 50 steps pushing lambda up against its bound, then 10 steps with the constraint met:
    # the projected variable leaves the bound as soon as Adam's momentum turns (a few
    # steps); the code's unprojected log lambda has integrated to ~5 and stays pinned.
    push = [1.0] * 50 + [-1.0] * 10
    projected = steps(jnp.float32(0.0), push, True)
    windup = steps(jnp.float32(0.0), push, False)
    assert float(jnp.exp(projected)) < 0.95
    assert float(windup) > 3.0 and float(jnp.clip(jnp.exp(windup), 0.0, 1.0)) == 1.0
    assert float(LG.project_log_multiplier(jnp.float32(-50.0), lo, hi)) == pytest.approx(
        math.log(LG.LOG_FLOOR_VALUE)
    )


def _tiny_state():
    """LAC with one hidden ReLU unit everywhere and hand-set weights (see below)."""
    cfg = lac.Config(
        head="linear", activation="relu", actor_hidden=(1,), lyapunov_hidden=(1,),
        alpha3=0.5, target_entropy=-1.0, alpha_init=0.5, lagrange_init=0.8, gamma=0.9,
    )  # fmt: skip
    agent = lac.make(1, 1, cfg)
    st = agent.init(jax.random.key(0))
    # actor: mean = 0.3, log_std = -20 for every obs -> a~ = tanh(0.3) deterministically
    actor = [
        {"w": jnp.zeros((1, 1)), "b": jnp.zeros(1)},
        {"w": jnp.zeros((1, 2)), "b": jnp.array([0.3, -20.0])},
    ]
    # L(s, a) = 2 relu(s + a) + 0.1 (linear head)
    lyap = [
        {"w": jnp.ones((2, 1)), "b": jnp.zeros(1)},
        {"w": jnp.array([[2.0]]), "b": jnp.array([0.1])},
    ]
    st = st._replace(actor=actor, lyapunov=lyap, target_actor=actor, target_lyapunov=lyap)
    return agent, st


def _batch():
    tr = Transition(
        obs=jnp.array([[1.0], [0.5]]), action=jnp.array([[0.2], [-0.4]]),
        reward=jnp.zeros(2), cost=jnp.array([1.0, 2.0]), safety_cost=jnp.zeros(2),
        next_obs=jnp.array([[0.0], [2.0]]), terminated=jnp.array([0.0, 1.0]),
        truncated=jnp.zeros(2),
    )  # fmt: skip
    return OffPolicyBatch(tr, tr, jnp.array(False))


def test_lac_update_matches_hand_computation():
    agent, st = _tiny_state()
    batch = _batch()
    _, m = agent.update(jax.random.key(1), st, batch, 1.0)
    L = lambda s, a: 2.0 * max(s + a, 0.0) + 0.1
    a = math.tanh(0.3)
    # log pi of u = mean exactly (std e^-20): -log std - log(2 pi)/2 - log(1 - tanh^2)
    logp = 20.0 - 0.5 * math.log(2 * math.pi) - math.log(1 - a * a)
    l_sa = [L(1.0, 0.2), L(0.5, -0.4)]
    delta = np.mean([L(0.0, a) - l_sa[0] + 0.5 * 1.0, L(2.0, a) - l_sa[1] + 0.5 * 2.0])
    targets = [1.0 + 0.9 * L(0.0, a), 2.0]  # second transition is terminal
    assert float(m[M.LYAPUNOV_DELTA]) == pytest.approx(delta, rel=1e-4)
    assert float(m[M.ACTOR_LOSS]) == pytest.approx(0.8 * delta + 0.5 * logp, rel=1e-4)
    assert float(m[M.LAGRANGE_LOSS]) == pytest.approx(-math.log(0.8) * delta, rel=1e-4)
    assert float(m[M.ALPHA_LOSS]) == pytest.approx(-math.log(0.5) * (logp - 1.0), rel=1e-4)
    l_loss = 0.5 * np.mean([(l_sa[i] - targets[i]) ** 2 for i in range(2)])
    assert float(m[M.LYAPUNOV_LOSS]) == pytest.approx(l_loss, rel=1e-4)
    assert float(m[M.LAGRANGE_MULTIPLIER]) == pytest.approx(0.8, rel=1e-6)


def test_zero_gradient_through_target_networks():
    agent, st = _tiny_state()
    batch = _batch()

    def metric(tgt_actor, tgt_lyap, online_lyap, name):
        s = st._replace(target_actor=tgt_actor, target_lyapunov=tgt_lyap, lyapunov=online_lyap)
        return agent.update(jax.random.key(1), s, batch, 1.0)[1][name]

    g = jax.grad(metric, argnums=(0, 1, 2))(
        st.target_actor, st.target_lyapunov, st.lyapunov, M.LYAPUNOV_LOSS
    )
    assert all(float(jnp.abs(x).max()) == 0.0 for x in jax.tree.leaves(g[:2]))
    assert max(float(jnp.abs(x).max()) for x in jax.tree.leaves(g[2])) > 0.0


def test_sum_of_squares_head_is_nonnegative():
    p = C.lyapunov_init(jax.random.key(0), 3, 1, (8,), "sum_of_squares", 4)
    xs = jax.random.normal(jax.random.key(1), (64, 3)) * 5
    vals = jax.vmap(lambda x: C.lyapunov_apply(p, x, jnp.ones(1), "tanh", "sum_of_squares"))(xs)
    assert float(vals.min()) >= 0.0


PROBE = OffPolicyConfig(
    num_envs=2, total_steps=1200, steps_per_iter=20, grad_steps_per_iter=20, batch_size=32,
    buffer_size=200, warmup_steps=20, eval_every=1200, eval_episodes=1, lr_decay=False,
)  # fmt: skip


@pytest.mark.parametrize(
    "kind, expected",
    [("value", 2.0 / (1 - 0.5)), ("cost", 2.0), ("horizon", 3 * 2.0)],
)
def test_probe_constant_cost(kind, expected):
    """Constant cost c = 2: value -> c/(1-gamma) = 4, cost -> c, horizon N=3 -> 3c."""
    cfg = lac.Config(
        lyapunov=kind, horizon=3, alpha3=0.5, actor_hidden=(8,), lyapunov_hidden=(16,),
        lyapunov_features=4, gamma=0.5, lr_lyapunov=1e-2, tau=0.1, target_entropy=-1.0,
    )  # fmt: skip
    oc = PROBE if kind != "horizon" else OffPolicyConfig(**{**PROBE.__dict__, "horizon": 3})
    trainer = make_train(ConstCostEnv(cost=2.0), (), lac.make(2, 1, cfg), oc)
    carry, m = jax.jit(trainer.train)(jax.random.key(0))
    acts = jnp.linspace(-1, 1, 5)[:, None]
    vals = jax.vmap(lambda a: C.lyapunov_apply(carry.agent.lyapunov, jnp.zeros(2), a, "tanh",
                                               "sum_of_squares"))(acts)  # fmt: skip
    np.testing.assert_allclose(np.asarray(vals), expected, rtol=0.05)


def test_default_configs_follow_table_5_3():
    assert lac.default_config("cartpole-cost").alpha3 == 1.0
    c = lac.default_config("cartpole-cost", lyapunov="cost")
    assert c.alpha3 == 0.8 and c.target_entropy == -1.0 and c.gamma == 0.99
    assert lac.default_config("quadrotor-cost").target_entropy == -6.0
    code = lac.default_config("cartpole-cost", source="code")
    assert code.activation == "relu" and code.gamma == 0.995
    with pytest.raises(ValueError, match="lagrange_init"):
        lac.Config(lagrange_init=2.0)
