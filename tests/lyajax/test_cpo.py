"""CPO / LCPO agents: config validation, the alpha3 schedule, one policy step.

Smoke and learning runs through the on-policy trainer: ``test_learning_cpo.py``.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import algos
from lyajax.agents import cpo, lcpo
from lyajax.agents import onpolicy_common as opc
from lyajax.losses import lyapunov as LY
from lyajax.losses import trust_region as tr

# --- configs -----------------------------------------------------------------------


#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``step_fn``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_cpo")


@pytest.mark.parametrize(
    "module, field, value, match",
    [
        (cpo, "max_kl", 0.0, r"cpo\.Config\.max_kl = 0\.0 is outside the allowed range \(0, 1\]"),
        (cpo, "backtrack_factor", 1.0, r"cpo\.Config\.backtrack_factor = 1\.0 .*\(0, 1\)"),
        (cpo, "cg_iters", 0, r"cpo\.Config\.cg_iters = 0 must be an integer >= 1"),
        (cpo, "constraint_estimator", "max", r"constraint_estimator = 'max'; allowed: thesis"),
        (cpo, "policy_hidden", (64, 0), r"cpo\.Config\.policy_hidden"),
        (lcpo, "alpha3_max", 1e-10, r"lcpo\.Config\.alpha3_max = 1e-10 .*\[1e-09, 10\]"),
        (lcpo, "lyapunov_target", "q", r"lcpo\.Config\.lyapunov_target = 'q'; allowed"),
        (lcpo, "gamma", 1.0, r"lcpo\.Config\.gamma = 1\.0 .*\[0, 1\)"),
    ],
)
def test_bad_config_values_are_rejected(module, field, value, match):
    with pytest.raises(ValueError, match=match):
        module.Config(**{field: value})


def test_registry_and_defaults():
    for name in ("cpo", "lcpo"):
        mod = algos.module(name)
        assert mod.FAMILY == "on_policy"
        cfg = mod.default_config("point-circle")
        assert cfg.max_kl == 0.01 and cfg.cg_iters == 10 and cfg.backtrack_steps == 15
        hp = cfg.hparams()
        assert all(jnp.asarray(v).dtype == jnp.float32 for v in hp)
    assert lcpo.default_config("point-circle").alpha3_max == 0.2
    tc = dataclasses.replace(
        algos.loop_config("cpo", "point-circle"), total_steps=100_000, eval_every=10_000
    )
    assert tc.steps_per_iteration == 10_000  # notes §1.8 batch


# --- alpha3 ------------------------------------------------------------------------


def test_alpha3_follows_eq_4_13_step_by_step():
    flags = [True, False, True, True, False] + [True] * 60 + [False] * 3
    step = jax.jit(LY.alpha3_thesis)  # LCPO's eq. (4-13) step
    a, a_ref = jnp.float32(1e-9), 1e-9
    for f in flags:
        a = step(a, jnp.bool_(f), jnp.float32(0.2))
        a_ref = min((1.5 if f else 1.01) * a_ref, 0.2)
        assert float(a) == pytest.approx(a_ref, rel=1e-5)
    assert float(a) == pytest.approx(0.2)  # capped


def test_unfinished_path_signal():
    b = jnp.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.5]])  # [T=3, N=2]
    done = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    # env 0: cost only before its episode ended; env 1: cost in its unfinished path
    assert bool(lcpo.unfinished_path_cost(b, done))
    b2 = b.at[2, 1].set(0.0)
    assert not bool(lcpo.unfinished_path_cost(b2, done))


def _synthetic_rollout(safety_cost):
    from lyajax.types import Rollout, Transition

    t_len, n, obs_size, act_size = 3, 2, 4, 2
    obs = jax.random.normal(jax.random.key(0), (t_len, n, obs_size))
    z = jnp.zeros((t_len, n))
    trs = Transition(
        obs=obs,
        action=jnp.zeros((t_len, n, act_size)),
        reward=z + 1.0,
        cost=z,
        safety_cost=z + safety_cost,
        next_obs=obs + 0.1,
        terminated=z,
        truncated=z,
    )
    extras = {
        "log_prob": z,
        "mean": jnp.zeros((t_len, n, act_size)),
        "log_std": jnp.zeros((t_len, n, act_size)),
    }
    return Rollout(trs, extras, obs[-1], jnp.float32(0.0), jnp.float32(0.0))


def test_lcpo_update_applies_the_alpha3_rule():
    agent = lcpo.make(4, 2, lcpo.Config())
    state = agent.init(jax.random.key(1))
    update = jax.jit(agent.update)
    a0 = float(state.duals["alpha3"])
    assert a0 == pytest.approx(1e-9)
    unsafe, _ = update(jax.random.key(2), state, _synthetic_rollout(0.5), jnp.float32(1.0))
    safe, metrics = update(jax.random.key(2), state, _synthetic_rollout(0.0), jnp.float32(1.0))
    assert float(unsafe.duals["alpha3"]) == pytest.approx(1.5 * a0, rel=1e-5)
    assert float(safe.duals["alpha3"]) == pytest.approx(1.01 * a0, rel=1e-5)
    assert float(metrics["train/alpha3"]) == pytest.approx(a0)  # constraint used the old value
    assert float(unsafe.duals["lagrange_multiplier"]) >= 0.0


# --- one policy step on a synthetic batch ------------------------------------------


@pytest.fixture(scope="module")
def step_fn():
    config = cpo.Config(cg_damping=0.1)
    obs_size, act_size, n = 5, 2, 256
    policy = cpo.init_params(jax.random.key(0), obs_size, act_size, config)["policy"]
    obs = jax.random.normal(jax.random.key(1), (n, obs_size))
    mean, log_std = opc.policy_apply(policy, obs)
    action = mean + jnp.exp(log_std) * jax.random.normal(jax.random.key(2), mean.shape)
    adv = jax.random.normal(jax.random.key(3), (n,))
    w = jax.random.normal(jax.random.key(4), (n,)) + 0.5 * adv  # correlated with the reward
    batch = {"obs": obs, "action": action, "adv": adv}

    @jax.jit
    def run(c):
        new, metrics = cpo.policy_step(
            jax.random.key(5), policy, batch, w, c, config.hparams(), config
        )
        mean1, log_std1 = opc.policy_apply(new, obs)
        from lyajax.distributions import gaussian_kl, gaussian_log_prob

        kl = jnp.mean(gaussian_kl(mean, log_std, mean1, log_std1))
        logp0 = gaussian_log_prob(action, mean, log_std)
        ratio = jnp.exp(gaussian_log_prob(action, mean1, log_std1) - logp0)
        return metrics, kl, jnp.mean(ratio * adv) - jnp.mean(adv), jnp.mean(ratio * w), jnp.mean(w)

    return run


@pytest.mark.parametrize("c", [-0.01, 0.01, 10.0])
def test_policy_step_respects_kl_and_constraint(step_fn, c):
    metrics, kl, surr_gain, cons, cons0 = step_fn(jnp.float32(c))
    assert float(metrics["train/line_search_accepted"]) == 1.0
    assert float(kl) <= 0.01 + 1e-6
    assert float(kl) == pytest.approx(float(metrics["train/kl"]), rel=1e-4)
    change = float(cons - cons0)
    if c < 0:  # feasible: the constraint holds after the step, the surrogate improved
        assert int(metrics["train/cpo_case"]) >= tr.CASE_PARTIAL
        assert c + change <= 1e-6
        assert float(surr_gain) >= -1e-6
    else:  # infeasible: recovery decreases the constraint
        assert int(metrics["train/cpo_case"]) in (tr.CASE_INFEASIBLE, tr.CASE_RECOVERY)
        assert change < 0.0
    if c == 10.0:
        assert int(metrics["train/cpo_case"]) == tr.CASE_INFEASIBLE


@pytest.mark.parametrize("estimator", ["thesis", "code"])
def test_cpo_constraint_value_estimators(estimator):
    config = cpo.Config(constraint_estimator=estimator, safety_threshold=2.0, gamma=0.9)
    state = cpo.make(4, 2, config).init(jax.random.key(0))
    rollout = _synthetic_rollout(0.5)  # [T=3, N=2], b = 0.5 everywhere
    rollout = rollout._replace(episode_safety_cost=jnp.float32(1.2), episodes_ended=jnp.float32(2))
    prep = cpo.prepare(state, rollout, config)
    w, c, targets, _ = cpo.cpo_constraint(config)(state, rollout, prep)
    if estimator == "thesis":  # c = mean(b) - (1 - gamma) d
        assert float(c) == pytest.approx(0.5 - 0.1 * 2.0, rel=1e-5)
    else:  # c = (S - d) / T_ep with T_ep = T*N / episodes = 3
        assert float(c) == pytest.approx((1.2 - 2.0) / 3.0, rel=1e-5)
    assert w.shape == (3, 2) and float(jnp.abs(jnp.mean(w))) < 1e-5  # centred A_c
    assert targets.shape == (3, 2)


def test_policy_step_vmaps_over_max_kl():
    config = cpo.Config()
    obs_size, act_size, n = 3, 1, 128
    policy = cpo.init_params(jax.random.key(0), obs_size, act_size, config)["policy"]
    obs = jax.random.normal(jax.random.key(1), (n, obs_size))
    mean, log_std = opc.policy_apply(policy, obs)
    action = mean + jnp.exp(log_std) * jax.random.normal(jax.random.key(2), mean.shape)
    batch = {"obs": obs, "action": action, "adv": jax.random.normal(jax.random.key(3), (n,))}
    w = jax.random.normal(jax.random.key(4), (n,))

    def one(max_kl):
        hp = config.hparams()._replace(max_kl=max_kl)
        return cpo.policy_step(jax.random.key(5), policy, batch, w, jnp.float32(-1.0), hp, config)

    bounds = jnp.array([0.01, 0.001], jnp.float32)
    _, metrics = jax.jit(jax.vmap(one))(bounds)
    kl = np.asarray(metrics["train/kl"])
    assert np.all(kl <= np.asarray(bounds) + 1e-7) and kl[1] < kl[0]
