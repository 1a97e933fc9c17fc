"""CRM (thesis §4-4): closed-form W2 and KL against numerical references, and a brief
training run on two synthetic constraint classes that separates their representations."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.base import make_state
from envs_jax.wrappers import CostHookParams, SafetyCostHook
from lyajax.models import crm

#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``trained``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_crm")


def test_w2_diagonal_matches_sorted_sample_coupling():
    # in 1-D the quantile (sorted) coupling is optimal, so sorted samples estimate W2^2;
    # with diagonal covariances W2^2 is the sum over dimensions
    rng = np.random.default_rng(0)
    m1, s1 = np.array([0.3, -1.0, 2.0]), np.array([0.5, 1.5, 0.2])
    m2, s2 = np.array([-0.4, 0.0, 2.5]), np.array([1.0, 0.7, 0.9])
    n = 200_000
    a = np.sort(m1 + s1 * rng.standard_normal((n, 3)), axis=0)
    b = np.sort(m2 + s2 * rng.standard_normal((n, 3)), axis=0)
    mc = np.sqrt(np.sum(np.mean((a - b) ** 2, axis=0)))
    w2 = float(crm.wasserstein2(m1, s1, m2, s2))
    assert w2 == pytest.approx(mc, rel=1e-2)
    assert float(crm.wasserstein2(m1, s1, m1, s1)) == 0.0
    one_d = float(crm.wasserstein2(jnp.array([1.0]), jnp.array([2.0]), jnp.array([0.0]),
                                   jnp.array([0.5])))  # fmt: skip
    assert one_d == pytest.approx(np.sqrt(1.0 + 1.5**2), rel=1e-6)


w2_full = jax.jit(crm.wasserstein2_full)


def test_w2_full_covariance():
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    d1, d2 = np.array([0.5, 2.0, 1.0]), np.array([1.5, 0.3, 4.0])
    c1, c2 = q @ np.diag(d1) @ q.T, q @ np.diag(d2) @ q.T  # commuting: W2^2 = |sqrt d1 - sqrt d2|^2
    m1, m2 = rng.standard_normal(3), rng.standard_normal(3)
    ref = np.sqrt(np.sum((m1 - m2) ** 2) + np.sum((np.sqrt(d1) - np.sqrt(d2)) ** 2))
    assert float(w2_full(m1, c1, m2, c2)) == pytest.approx(ref, rel=1e-4)
    # diagonal case equals the diagonal formula; non-commuting case is symmetric
    diag = w2_full(m1, np.diag(d1), m2, np.diag(d2))
    assert float(diag) == pytest.approx(float(crm.wasserstein2(m1, np.sqrt(d1), m2, np.sqrt(d2))),
                                        rel=1e-4)  # fmt: skip
    a = rng.standard_normal((3, 3))
    c3 = a @ a.T + 0.1 * np.eye(3)
    assert float(w2_full(m1, c1, m2, c3)) == pytest.approx(float(w2_full(m2, c3, m1, c1)), rel=1e-4)


@jax.jit
def _kl_and_bounds(key):
    k_z, k_p, k_elbo, k_zs = jax.random.split(key, 4)
    mean, std, c = jnp.array([0.5, -1.0]), jnp.array([0.4, 1.3]), jnp.float32(1.0)
    z = mean + std * jax.random.normal(k_z, (50_000, 2))
    log_q = -0.5 * jnp.sum(((z - mean) / std) ** 2 + 2 * jnp.log(std) + crm.LOG_2PI, -1)
    log_p = -0.5 * jnp.sum((z - c) ** 2 + crm.LOG_2PI, -1)
    kl = (crm.kl_to_prior(mean, std, c), jnp.mean(log_q - log_p))
    params = crm.init(k_p, 3, 2, hidden=(8,))
    x = jnp.array([0.2, -0.3, 0.9])
    sgvb = crm.elbo(params, k_elbo, x, c, samples=2_000)
    m, s = crm.encode(params, x)
    zs = m + s * jax.random.normal(k_zs, (2_000, 2))
    lq = -0.5 * jnp.sum(((zs - m) / s) ** 2 + 2 * jnp.log(s) + crm.LOG_2PI, -1)
    lp = -0.5 * jnp.sum((zs - c) ** 2 + crm.LOG_2PI, -1)
    rec = jax.vmap(lambda zl: crm.log_likelihood(params, x, zl))(zs)
    return kl, (sgvb, jnp.mean(rec + lp - lq))


def test_kl_and_bound_against_monte_carlo():
    (kl, kl_mc), (sgvb, full_mc) = _kl_and_bounds(jax.random.key(0))
    assert float(kl) == pytest.approx(float(kl_mc), rel=2e-2)
    # the SGVB bound (closed-form KL, eq. 4-18) equals the fully sampled bound
    # E_q[log p(x|z) + log p(z|c) - log q(z|x)] in expectation
    assert float(sgvb) == pytest.approx(float(full_mc), rel=4e-2)


@jax.jit
def _train_and_distances(x, label):
    n = x.shape[0] // 2
    params = crm.init(jax.random.key(0), 4, 2, hidden=(32,))
    before = crm.loss(params, jax.random.key(9), x, label)
    params, losses = crm.train(jax.random.key(1), params, x, label, steps=300, batch_size=64,
                               lr=3e-3)  # fmt: skip
    means, stds = jax.vmap(lambda xi: crm.encode(params, xi))(x)
    w = crm.wasserstein2(means[:, None], stds[:, None], means[None], stds[None])  # [2n, 2n]
    m1, s1 = crm.class_representation(params, x[n:])
    d = jax.vmap(lambda xi: crm.constraint_distance(params, xi, m1, s1))(x)
    return before, losses, w, d, params, (m1, s1)


N = 256


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(-1.0, 0.3, (N, 4)), rng.normal(1.0, 0.3, (N, 4))])
    label = np.repeat([0.0, 3.0], N).astype(np.float32)  # prior means N(0, I) and N(3, I)
    return x.astype(np.float32), label, _train_and_distances(x.astype(np.float32), label)


def test_training_separates_two_constraint_classes(trained):
    x, label, (before, losses, w, d, _, _) = trained
    n = N
    assert float(np.mean(losses[-20:])) < float(before)
    same = label[:, None] == label[None]
    within, between = float(np.mean(w[same])), float(np.mean(w[~same]))
    assert between > 3.0 * within
    # the distance to the "unsafe" class's representation (label 3) is smaller for each of
    # its members than for any member of the other class
    assert float(np.max(d[n:])) < float(np.min(d[:n]))


def test_learned_cost_as_the_safety_cost_of_an_env(trained):
    x, _, (*_, params, unsafe) = trained

    class Toy:  # obs = a fixed point of either class; the hand cost flags the second
        name, obs_size, action_size, max_steps = "toy", 4, 1, 5

        def reset(self, key, p):
            return make_state(jnp.asarray(x[0]), jnp.zeros(()), info={"violation": 0.0})

        def step(self, key, state, action, p):
            obs = jnp.where(action[0] > 0, jnp.asarray(x[N]), jnp.asarray(x[0]))
            b = (action[0] > 0).astype(jnp.float32)
            return make_state(obs, jnp.zeros(()), safety_cost=b, info={"violation": b})

    margin = 0.5 * float(crm.wasserstein2(*crm.class_representation(params, x[:N]), *unsafe))
    env = SafetyCostHook(Toy(), lambda p, o: crm.learned_cost(p, o, *unsafe, margin), params)
    assert env.obs_size == 4 and env.max_steps == 5  # forwarded
    p = CostHookParams((), params)

    @jax.jit
    def both(key):
        s0 = env.reset(key, p)
        return s0, env.step(key, s0, -jnp.ones(1), p), env.step(key, s0, jnp.ones(1), p)

    s0, safe, unsafe_state = both(jax.random.key(0))
    assert jax.tree.structure(s0) == jax.tree.structure(safe)  # auto-reset needs equal trees
    assert float(safe.safety_cost) == 0.0 and float(safe.info["true_safety_cost"]) == 0.0
    assert float(unsafe_state.safety_cost) > 0.0
    assert float(unsafe_state.info["true_safety_cost"]) == 1.0
