"""PPO, LPPO and SPPO with the categorical policy and the Nature CNN (pong, pong-safe).

Fast tests use small synthetic frame stacks (36x36x4, the smallest square input of the
Nature CNN) where the env is not needed, so only the CNN is compiled, and the agent/env
checks only trace shapes. Heavy: one jitted CNN update (seconds of XLA compile) and the
end-to-end CLI runs (the whole Pong trainer: minutes of compile on a 2-core CPU).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from lyajax.agents import lppo, ppo, sppo
from lyajax.agents import onpolicy_common as common
from lyajax.train.on_policy import OnPolicyConfig, eval_horizon, make_train
from lyajax.types import Rollout, Transition

SMALL = 36 * 36 * 4  # flat 36x36x4 stack: the convs give 8 -> 3 -> 1
N_ACT = 6


#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``pixel_lppo``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_pong_agents")


def _pixel_config(mod=ppo, **kw):
    base = mod.default_config("pong-safe")
    return dataclasses.replace(base, num_epochs=1, num_minibatches=2, **kw)


def test_default_configs_follow_table_5_1_pong_safe():
    for mod in (ppo, lppo, sppo):
        for name in ("pong", "pong-safe"):
            c = mod.default_config(name)
            assert (c.num_minibatches, c.learning_rate, c.ent_coef) == (4, 2.5e-4, 0.01)
            assert (c.num_epochs, c.clip_eps, c.gamma, c.gae_lambda) == (4, 0.1, 0.99, 0.95)
            assert (c.action_dist, c.network, c.normalize_obs) == (
                "categorical",
                "nature_cnn",
                False,
            )
    lc = lppo.default_config("pong-safe")
    assert (lc.alpha3_max, lc.alpha3_adaptive, lc.lyapunov_target) == (0.005, False, "cost")
    assert lc.lyapunov_net == "policy_head"
    # continuous envs keep the Gaussian MLP
    c = ppo.default_config("point-circle")
    assert (c.action_dist, c.network, c.normalize_obs) == ("gaussian", "mlp", True)


def test_config_for_env_reads_the_spaces():
    env, _ = envs_jax.make("pong-safe")
    c = ppo.config_for_env(ppo.Config(), env)
    assert (c.action_dist, c.network, c.normalize_obs) == ("categorical", "nature_cnn", False)
    cart, _ = envs_jax.make("cartpole-safe")
    assert ppo.config_for_env(ppo.Config(), cart) == ppo.Config()


def test_log_prob_and_entropy_by_hand():
    cfg = _pixel_config()
    logits = jnp.array([[2.0, 0.0, -1.0, 0.5, 0.5, -3.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    action = jnp.array([3, 5], jnp.int32)
    dist = {"logits": logits}
    # row 0: log-sum-exp by hand
    z = [2.0, 0.0, -1.0, 0.5, 0.5, -3.0]
    lse = math.log(sum(math.exp(v) for v in z))
    p0 = [math.exp(v - lse) for v in z]
    want_lp = [0.5 - lse, -math.log(6.0)]
    want_h = [-sum(p * math.log(p) for p in p0), math.log(6.0)]
    np.testing.assert_allclose(
        np.asarray(common.dist_log_prob(dist, action, cfg)), want_lp, rtol=1e-6
    )
    np.testing.assert_allclose(np.asarray(common.dist_entropy(dist, cfg)), want_h, rtol=1e-6)
    with pytest.raises(ValueError, match="integer index"):
        common.dist_log_prob(dist, jnp.array([0.3, 1.0]), cfg)


def test_categorical_mlp_branch_shapes():
    """A discrete env with vector observations: categorical head on the tanh MLP trunk
    (shapes only, ``jax.eval_shape``: nothing is compiled)."""
    cfg = ppo.Config(action_dist="categorical", hidden=(16, 8))
    agent = ppo.make(5, 3, cfg)
    state = jax.eval_shape(agent.init, jax.random.key(0))
    pol = state.params["policy"]
    assert set(pol) == {"trunk", "logits"} and pol["logits"]["w"].shape == (8, 3)
    assert state.params["value"][-1]["w"].shape == (8, 1)  # its own MLP, as for Gaussian
    a, ex = jax.eval_shape(lambda k, s: agent.act(k, s, jnp.zeros(5)), jax.random.key(0), state)
    assert (a.shape, a.dtype, ex["logits"].shape) == ((), jnp.int32, (3,))


def _rollout(seed, t_len=2, n=2, obs_size=SMALL):
    """A synthetic ``[T, N]`` pixel rollout (numpy draws: no eager XLA compiles)."""
    rng = np.random.default_rng(seed)
    shape = (t_len, n)
    pixels = lambda: jnp.asarray(rng.integers(0, 256, (*shape, obs_size)).astype(np.float32))
    f32 = lambda x: jnp.asarray(np.asarray(x, np.float32))
    return Transition(
        obs=pixels(),
        action=jnp.asarray(rng.integers(0, N_ACT, shape).astype(np.int32)),
        reward=f32(rng.choice([-1.0, 0.0, 1.0], shape)),
        cost=f32(np.zeros(shape)),
        safety_cost=f32(rng.uniform(0.0, 10.0, shape)),
        next_obs=pixels(),
        terminated=f32(np.zeros(shape)),
        truncated=f32(np.zeros(shape)),
    )


def _act_and_update(agent, state, tr, obs_size):
    """Act (stochastic and deterministic) on a rollout's observations, then one update
    with the sampled actions: ``((a, extras), (a_det, extras_det), new_state, metrics)``."""
    obs = tr.obs.reshape(-1, obs_size)
    keys = jax.random.split(jax.random.key(2), obs.shape[0])
    a, ex = jax.vmap(lambda k, o: agent.act(k, state, o))(keys, obs)
    a_det, ex_det = jax.vmap(lambda k, o: agent.act(k, state, o, True))(keys, obs)
    shape = tr.action.shape
    roll = Rollout(
        transitions=tr._replace(action=a.reshape(shape)),
        extras=jax.tree.map(lambda x: x.reshape((*shape, *x.shape[1:])), ex),
        last_obs=tr.next_obs[-1],
        episode_safety_cost=jnp.float32(0.0),
        episodes_ended=jnp.float32(0.0),
    )
    new, metrics = agent.update(jax.random.key(3), state, roll)
    return (a, ex), (a_det, ex_det), new, metrics


@pytest.fixture(scope="module")
def pixel_lppo():
    """One LPPO agent on 36x36x4 stacks and its (jitted) init (the orthogonal init's QR
    compiles are seconds on CPU)."""
    cfg = _pixel_config(lppo)
    agent = lppo.make(SMALL, N_ACT, cfg)
    return cfg, agent, jax.jit(agent.init)(jax.random.key(0))


def _random_state(agent, seed=0):
    """The agent's state with the shapes and dtypes of ``init`` but numpy-random floats
    (skips the orthogonal init's QR compiles; ``init`` itself runs in the heavy test)."""
    rng = np.random.default_rng(seed)
    shapes = jax.eval_shape(agent.init, jax.random.key(0))

    def fill(s):
        if jnp.issubdtype(s.dtype, jnp.floating):
            return jnp.asarray((0.05 * rng.standard_normal(s.shape)).astype(s.dtype))
        return jnp.zeros(s.shape, s.dtype)

    return jax.tree.map(fill, shapes)


def test_categorical_cnn_policy_shapes_and_dtypes():
    agent = lppo.make(SMALL, N_ACT, _pixel_config(lppo))
    state = _random_state(agent)
    p = state.params["policy"]
    assert [c["w"].shape for c in p["trunk"]["conv"]] == [
        (8, 8, 4, 32),
        (4, 4, 32, 64),
        (3, 3, 64, 64),
    ]
    assert p["trunk"]["dense"]["w"].shape == (64, 512)
    assert p["policy"]["w"].shape == (512, N_ACT)
    # value and Lyapunov heads: one dense layer each on the shared trunk (thesis §5-3-1)
    assert state.params["value"]["w"].shape == (512, 1)
    assert state.params["lyapunov"]["w"].shape == (512, 1)
    n = 3
    obs = jnp.asarray(np.random.default_rng(0).integers(0, 256, (n, SMALL)).astype(np.float32))

    @jax.jit
    def act_all(keys, obs):
        stoch = jax.vmap(lambda k, o: agent.act(k, state, o))(keys, obs)
        det = jax.vmap(lambda k, o: agent.act(k, state, o, True))(keys, obs)
        return stoch, det

    (a, ex), (a_det, ex_det) = act_all(jax.random.split(jax.random.key(2), n), obs)
    assert a.shape == (n,) and a.dtype == jnp.int32 and a_det.dtype == jnp.int32
    assert ex["logits"].shape == (n, N_ACT) and ex["log_prob"].shape == (n,)
    assert ex["logits"].dtype == jnp.float32
    assert np.all((np.asarray(a) >= 0) & (np.asarray(a) < N_ACT))
    logits = np.asarray(ex_det["logits"], np.float64)
    np.testing.assert_array_equal(np.asarray(ex["logits"]), np.asarray(ex_det["logits"]))
    np.testing.assert_array_equal(np.asarray(a_det), logits.argmax(-1))
    # log pi(a) from the extras equals the log-softmax of the logits at the sampled action
    lse = np.log(np.exp(logits - logits.max(-1, keepdims=True)).sum(-1)) + logits.max(-1)
    np.testing.assert_allclose(
        np.asarray(ex["log_prob"]), logits[np.arange(n), np.asarray(a)] - lse, atol=1e-5
    )
    assert len(set(np.round(logits[0], 6))) > 1  # logits depend on the parameters


def _check_update(state, new, metrics, parts):
    for k in ("train/loss", "train/policy_loss", "train/value_loss", "train/entropy"):
        assert np.isfinite(float(metrics[k])), k
    # near-uniform initial policy over 6 actions
    assert float(metrics["train/entropy"]) == pytest.approx(math.log(N_ACT), abs=1e-3)
    assert np.isfinite(float(metrics["train/lyapunov_loss"]))
    for part in parts:
        old, upd = jax.tree.leaves(state.params[part]), jax.tree.leaves(new.params[part])
        assert any(not np.array_equal(a, b) for a, b in zip(old, upd)), part
        assert all(np.all(np.isfinite(b)) for b in upd), part
    # alpha3 is held at Table 5-1's 0.005 (no adaptive footnote for Pong-Safe)
    assert float(new.duals["alpha3"]) == pytest.approx(0.005)
    assert int(new.num_updates) == 1


@pytest.mark.heavy
def test_lppo_update_step_on_pixels(pixel_lppo):
    """One jitted LPPO update on the Nature CNN (PPO's loss, value and Lyapunov heads on
    the shared trunk). Heavy: the update's XLA compile is about 8.5 s of CPU time on the
    2-core development machine (2026-12-16; 18 s wall there under load), beyond this
    file's share of the CI budget; log-probs and entropy are checked by hand above."""
    _, agent, state = pixel_lppo
    logits = common.dist_apply(state.params["policy"], jnp.zeros(SMALL), _pixel_config())
    assert np.all(np.abs(np.asarray(logits["logits"])) < 0.5)  # logits gain 0.01: near uniform
    tr = _rollout(1)
    _, _, new, metrics = jax.jit(lambda s, t: _act_and_update(agent, s, t, SMALL))(state, tr)
    _check_update(state, new, metrics, ("policy", "value", "lyapunov"))
    # the trunk is shared: its gradient moved the convolutions
    old, upd = state.params["policy"]["trunk"], new.params["policy"]["trunk"]
    assert not np.array_equal(old["conv"][0]["w"], upd["conv"][0]["w"])


# --- errors at build / trace time ---------------------------------------------------


@pytest.mark.parametrize(
    "mod,changes,match",
    [
        (ppo, {"action_dist": "gaussian"}, "needs action_dist = 'categorical'"),
        (ppo, {"normalize_obs": True}, "scaled by 1/255"),
        (lppo, {"lyapunov_net": "separate"}, "shares the CNN trunk"),
        (ppo, {"network": "resnet"}, "allowed: mlp, nature_cnn"),
    ],
)
def test_bad_pixel_configs_are_refused(mod, changes, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(mod.default_config("pong-safe"), **changes)


def test_non_square_obs_refused_for_cnn():
    agent = ppo.make(1000, N_ACT, _pixel_config())
    with pytest.raises(ValueError, match="square stack"):
        agent.init(jax.random.key(0))


_TINY = OnPolicyConfig(
    num_envs=1, unroll_length=4, total_steps=4, eval_every=4, eval_episodes=1, eval_max_steps=2
)


def test_gaussian_policy_on_pong_is_refused():
    env, params = envs_jax.make("pong")
    agent = ppo.make(env.obs_size, env.action_size, ppo.Config(normalize_obs=False))
    with pytest.raises(ValueError, match=r"discrete actions \(Discrete\(6\)"):
        make_train(env, params, agent, _TINY)


def test_categorical_policy_on_continuous_env_is_refused():
    env, params = envs_jax.make("cartpole-safe")
    cfg = ppo.Config(action_dist="categorical", num_minibatches=1)
    agent = ppo.make(env.obs_size, 3, cfg)
    with pytest.raises(ValueError, match="continuous actions"):
        make_train(env, params, agent, _TINY)


def test_logits_count_must_match_the_action_set():
    env, params = envs_jax.make("pong")
    agent = ppo.make(
        env.obs_size, 7, dataclasses.replace(ppo.default_config("pong"), num_minibatches=1)
    )
    with pytest.raises(ValueError, match="7 logits but the env has 6 actions"):
        make_train(env, params, agent, _TINY)


@pytest.mark.parametrize("mod", [lppo, sppo])
def test_lagrangian_agent_needs_a_safety_cost(mod):
    env, params = envs_jax.make("pong")
    cfg = dataclasses.replace(mod.default_config("pong"), num_minibatches=1)
    agent = mod.make(env.obs_size, env.action_size, cfg)
    with pytest.raises(ValueError, match="pong has no safety cost"):
        make_train(env, params, agent, _TINY)


def test_out_of_range_and_float_actions_refused_by_pong():
    env, params = envs_jax.make("pong-safe")
    state = jax.eval_shape(env.reset, jax.random.key(0), params)
    step = lambda a: jax.eval_shape(lambda s: env.step(jax.random.key(1), s, a, params), state)
    with pytest.raises(ValueError, match="outside the allowed range"):
        step(jnp.int32(6))
    with pytest.raises(ValueError, match="continuous action"):
        step(jnp.zeros((6,), jnp.float32))
    assert step(jnp.int32(5)).obs.shape == (env.obs_size,)


def test_eval_horizon_of_pong():
    env, _ = envs_jax.make("pong-safe")
    assert env.max_steps == 1_000_000 and eval_horizon(env) == 27_000
    short, _ = envs_jax.make("pong-safe", max_steps=100)
    assert eval_horizon(short) == 100
    cart, _ = envs_jax.make("cartpole-safe")
    assert eval_horizon(cart) == cart.max_steps


# --- end to end (the whole Pong trainer is compiled: minutes on 2 CPU cores) ----------

_CLI_SETS = [
    "num_envs=2",
    "unroll_length=8",
    "eval_every=16",
    "eval_episodes=1",
    "eval_max_steps=4",
]


@pytest.mark.heavy
@pytest.mark.parametrize("algo,env", [("ppo", "pong"), ("lppo", "pong-safe")])
def test_cli_train_and_eval(tmp_path, algo, env):
    from lyajax import cli

    out = tmp_path / algo
    args = ["train", "--algo", algo, "--env", env, "--steps", "16", "--out", str(out)]
    for s in _CLI_SETS:
        args += ["--set", s]
    assert cli.main([*args, "--no-progress"]) in (0, None)
    lines = (out / "metrics.csv").read_text().strip().splitlines()
    assert len(lines) == 2 and "eval/return" in lines[0]
    assert list(out.glob("*.png")) or list((out / "plots").glob("*.png"))
    rc = cli.main(["eval", str(out), "--episodes", "2", "--set", "max_steps=5"])
    assert rc in (0, None)
    assert list((out / "eval").glob("*"))
