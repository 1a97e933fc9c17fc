"""The certificate on a linear system with a known quadratic Lyapunov function.

s' = A s with A = diag(0.8, 0.6) and the step cost c = |s|^2. P = diag(1/(1 - 0.64),
1/(1 - 0.36)) solves A'PA - P = -I, so L(s) = s'Ps decreases by exactly c at every state:
the residual is (alpha3 - 1) c, the largest alpha3 that holds is 1 (pointwise and in
expectation), and L/c lies between the eigenvalues of P (alpha1, alpha2 of thesis A-3).
Seed 1 of the same program has a dip of depth h planted into L at p: a wrong L whose
violation the adversarial search must find.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.base import make_state
from lyajax.certify import stats
from lyajax.certify.certificate import certify_policy
from lyajax.certify.spec import LyapunovSpec, check_supported

A = np.array([0.8, 0.6], np.float32)
P = 1.0 / (1.0 - A**2)  # diagonal of P
PLANT = np.array([0.6, -0.6], np.float32)
WIDTH = 0.3
ALPHA3 = 0.5


#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``certificate``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_certify")


class Linear:
    name, obs_size, action_size, max_steps = "linear", 2, 1, 15

    def default_params(self):
        return ()

    def reset(self, key, params):
        s = jax.random.uniform(key, (2,), jnp.float32, -1.0, 1.0)
        return make_state(s, s)

    def step(self, key, state, action, params):
        s = state.sim
        nxt = jnp.asarray(A) * s + 0.0 * action[0]
        trunc = state.t + 1 >= self.max_steps
        return make_state(nxt, nxt, cost=jnp.sum(s * s), t=state.t + 1, truncated=trunc)


def act(key, st, obs, deterministic=False):
    return jnp.zeros(1), {}


def lyapunov(st, obs, action):
    dip = st["h"] * jnp.exp(-jnp.sum((obs - PLANT) ** 2) / WIDTH**2)
    return jnp.sum(jnp.asarray(P) * obs * obs) - dip


SPEC = LyapunovSpec(
    "linear", "mss", "cost", lyapunov, lambda st: jnp.float32(ALPHA3), lambda st: jnp.float32(0.9)
)


@pytest.fixture(scope="module")
def certificate():
    states = {"h": jnp.array([0.0, 2.0])}  # seed 0: the exact L; seed 1: planted dip
    return certify_policy(
        Linear(), (), act, states, [0, 1], SPEC, episodes=64, starts=16, search_steps=40,
        noise_keys=2, verify_keys=2, slice_dims=(0, 1), grid=9,
    )  # fmt: skip


def test_exact_lyapunov_function_holds_with_the_analytic_margin(certificate):
    record, arrays = certificate
    s0 = record["seeds"][0]
    assert s0["checked"] == s0["transitions"] == 64 * Linear.max_steps
    assert s0["episode_length_mean"] == Linear.max_steps
    assert s0["violation_rate"] == 0.0 and s0["holds_in_expectation"]
    # residual = (alpha3 - 1) c exactly: both margins are 1 (float32 rounding only)
    assert s0["alpha3_margin_pointwise"] == pytest.approx(1.0, abs=2e-3)
    assert s0["alpha3_margin_expectation"] == pytest.approx(1.0, abs=1e-4)
    np.testing.assert_allclose(s0["residual_quantiles"]["1"], 0.0, atol=1e-6)
    assert s0["residual_quantiles"]["1"] <= 0
    # L/c lies between the eigenvalues of P and reaches close to both on 960 samples
    assert P.min() - 1e-3 <= s0["alpha1"] < P.min() + 0.1
    assert P.max() - 0.1 < s0["alpha2"] <= P.max() + 1e-3
    bound = s0["alpha2"] * 0.1 / (s0["alpha1"] * 0.9 * (1 + ALPHA3 - 0.9)) * s0["mean_first_cost"]
    assert s0["bound_a7"] == pytest.approx(bound, rel=1e-6)
    assert s0["adversarial"]["violations_found"] == 0
    assert s0["adversarial"]["max_residual_fresh_keys"] <= 1e-6
    assert arrays["slice_residual"].shape == (2, 9, 9)


def test_adversarial_search_finds_the_planted_violation(certificate):
    record, _ = certificate
    s1 = record["seeds"][1]
    adv = s1["adversarial"]
    assert adv["violations_found"] > 0 and adv["max_residual_fresh_keys"] > 0.1
    assert np.linalg.norm(np.asarray(adv["worst_state"]) - PLANT) < 2 * WIDTH
    # the search stays inside the box of visited states
    assert np.all(np.asarray(adv["worst_state"]) >= np.asarray(adv["box_low"]) - 1e-6)
    assert np.all(np.asarray(adv["worst_state"]) <= np.asarray(adv["box_high"]) + 1e-6)
    assert s1["alpha3_margin_pointwise"] is None or s1["alpha3_margin_pointwise"] < 1.0


def test_margins_by_hand():
    d_l = np.array([-2.0, -1.0, -0.5, 0.0])
    c = np.array([1.0, 2.0, 0.25, 0.0])
    m = stats.margins(d_l, c)
    assert m["alpha3_margin_pointwise"] == pytest.approx(0.5)  # min(2, 0.5, 2)
    assert m["alpha3_margin_expectation"] == pytest.approx(3.5 / 3.25)
    assert (
        stats.margins(np.array([0.1, -1.0]), np.array([0.0, 1.0]))["alpha3_margin_pointwise"]
        is None
    )  # a rise where c = 0: no alpha3 holds


def test_horizon_sum_check_by_hand():
    """Geometric cost c_t = rho^t and L = the exact 3-step sum: the exact sum's margin is
    1 - rho^3; steps whose t + 3 lies past an episode's end are left out."""
    rho, n, t_len = 0.8, 3, 20
    c = np.tile(rho ** np.arange(t_len), (2, 1))
    alive = np.ones((2, t_len), bool)
    alive[1, 12:] = False  # the second episode ends after 12 steps
    c[1, 12:] = 99.0  # whatever is stored after the end must not count
    lyap = np.stack([sum(np.roll(c[e], -k) for k in range(n)) for e in range(2)])
    lyap[1, 9:] = -5.0  # L where t + 3 >= 12: not counted either
    h = stats.horizon_sum_check(lyap, c, alive, n, alpha3=0.4)
    assert h["samples"] == (t_len - n) + (12 - n)
    assert h["exact_sum_margin_expectation"] == pytest.approx(1 - rho**n)
    assert h["fit_corr"] == pytest.approx(1.0) and h["fit_mean_ratio"] == pytest.approx(1.0)
    assert h["exact_sum_holds_in_expectation"] is True  # 0.488 >= 0.4
    ones = np.ones((1, 10))
    flat = stats.horizon_sum_check(3.0 * ones, ones, ones, n, alpha3=0.8)
    assert flat["exact_sum_margin_expectation"] == pytest.approx(0.0)  # cost never shrinks
    assert flat["exact_sum_holds_in_expectation"] is False and flat["fit_corr"] is None
    assert stats.horizon_sum_check(lyap[:, :3], c[:, :3], alive[:, :3], n, 0.4) is None


def test_nan_critic_and_unsupported_algorithm_are_named():
    nan = np.full((1, 3), np.nan)
    ok = np.ones((1, 3))
    with pytest.raises(ValueError, match="L\\(s\\) is not finite on 3 visited"):
        stats.seed_statistics("mss", nan, ok, ok, ok, ok, alpha3=0.5, gamma=0.9)
    with pytest.raises(ValueError, match="'sac' has no Lyapunov critic.*supported: lac, lsac"):
        check_supported("sac")


def test_env_without_observable_state_is_refused_before_rollouts():
    class Hidden(Linear):
        def reset(self, key, params):
            s = jax.random.uniform(key, (2,), jnp.float32, -1.0, 1.0)
            return make_state(s, {"s": s})

    with pytest.raises(ValueError, match="hidden: its simulator state is not its observation"):
        certify_policy(Hidden(), (), act, {"h": jnp.zeros(1)}, [0], SPEC, env_name="hidden")
    with pytest.raises(ValueError, match="--episodes 0: must be >= 1"):
        certify_policy(Linear(), (), act, {"h": jnp.zeros(1)}, [0], SPEC, episodes=0)


@pytest.mark.parametrize(
    "name, dims",
    [("cartpole-cost", (2, 3)), ("cartpole-safe", (0, 1)), ("point-circle", (0, 1))],
)
def test_default_slice_is_the_envs_map_dims(name, dims):
    # CartPole-Safe's UUB map shows the constrained x, x_dot, not the balance angle
    import envs_jax
    from lyajax.certify.certificate import default_slice

    env, _ = envs_jax.make(name)
    assert default_slice(env) == dims
