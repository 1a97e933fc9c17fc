"""CPO / LCPO agents: config validation, the alpha3 schedule, one policy step, a smoke run."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.registry import make as make_env
from lyajax import algos
from lyajax.agents import cpo, lcpo
from lyajax.agents import onpolicy_common as opc
from lyajax.losses import trust_region as tr
from lyajax.train.on_policy import OnPolicyConfig, make_train

# --- configs -----------------------------------------------------------------------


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
    tc = cpo.default_trainer_config(total_steps=100_000, eval_every=10_000)
    assert tc.steps_per_iteration == 10_000  # notes §1.8 batch


# --- alpha3 ------------------------------------------------------------------------


def test_alpha3_follows_eq_4_13_step_by_step():
    flags = [True, False, True, True, False] + [True] * 60 + [False] * 3
    step = jax.jit(lcpo.next_alpha3)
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


# --- smoke runs through the on-policy trainer ---------------------------------------


def _trainer(module, **cfg):
    env, params = make_env("point-circle")
    agent = module.make(env.obs_size, env.action_size, module.Config(**cfg))
    tc = OnPolicyConfig(
        num_envs=4, unroll_length=65, total_steps=4 * 65 * 4, eval_every=4 * 65 * 2, eval_episodes=2
    )
    return make_train(env, params, agent, tc)


@pytest.fixture(scope="module", params=["cpo", "lcpo"])
def smoke(request):
    module = cpo if request.param == "cpo" else lcpo
    trainer = _trainer(module)
    fn = jax.jit(trainer.train)
    key = jax.random.key(7)
    return request.param, fn, fn(key), key


def test_smoke_training_metrics_are_finite(smoke):
    name, _, (carry, metrics), _ = smoke
    for k in (
        "eval/return",
        "eval/safety_cost",
        "train/kl",
        "train/lagrange_multiplier",
        "train/value_loss",
        "train/cpo_case",
        "train/step_fraction",
    ):
        assert k in metrics and metrics[k].shape == (2,), k
    for k, v in metrics.items():
        assert np.all(np.isfinite(np.asarray(v))), k
    assert np.all(np.asarray(metrics["train/kl"]) <= 0.01 + 1e-6)
    if name == "lcpo":
        assert "train/alpha3" in metrics and "train/lyapunov_loss" in metrics
        a3 = np.asarray(carry.agent_state.duals["alpha3"])
        assert 1e-9 < a3 <= 0.2  # 4 updates of eq. (4-13) from 1e-9
    for leaf in jax.tree.leaves(carry.agent_state.params):
        assert np.all(np.isfinite(np.asarray(leaf)))


def test_smoke_same_key_same_result(smoke):
    _, fn, (_, metrics), key = smoke
    _, again = fn(key)
    for k in metrics:
        np.testing.assert_array_equal(np.asarray(metrics[k]), np.asarray(again[k]), err_msg=k)
