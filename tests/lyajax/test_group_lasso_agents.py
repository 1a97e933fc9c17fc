"""Group lasso (thesis chapter 7) in LAC and LDDPG: the ``group_lasso`` option, its
compression metrics, and its checks (the λ = 0 default leaves the stored reference outputs
of ``test_reference_outputs.py`` unchanged).

The runs that compile an update (about 15-25 s each on the shared 2-core CPU box) are
heavy; CI keeps the traced checks (which metrics exist) and the option checks, and DDPG's
compiled run in ``test_reduction.py`` exercises the same :func:`reduction.actor_group_lasso`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import pytest

from lyajax import reduction as R
from lyajax.agents import lac, lddpg
from lyajax.overrides import parse_sets
from lyajax.types import OffPolicyBatch, Transition

TINY = {
    "lac": dict(actor_hidden=(16, 16, 8), lyapunov_hidden=(8,), lyapunov_features=4),
    "lddpg": dict(actor_hidden=(16, 16, 8), critic_hidden=(8,), lyapunov_hidden=(8,)),
}
MODULES = {"lac": lac, "lddpg": lddpg}


def _batch() -> OffPolicyBatch:
    sizes = {"obs": (8, 4), "action": (8, 1), "next_obs": (8, 4)}
    keys = jax.random.split(jax.random.key(1), len(Transition._fields))
    tr = Transition(
        *(
            jax.random.normal(k, sizes.get(f, (8,)))
            for k, f in zip(keys, Transition._fields, strict=True)
        )
    )
    tr = tr._replace(terminated=jnp.zeros(8), safety_cost=jnp.abs(tr.safety_cost))
    return OffPolicyBatch(tr, tr, jnp.ones((), bool), None)


def _agent(algo: str, lambdas):
    extra = {"lyapunov": "cost", "alpha3": 0.5} if algo == "lac" else {}  # smaller program
    cfg = MODULES[algo].Config(**TINY[algo], **extra, lr_actor=0.05, group_lasso=lambdas)
    return MODULES[algo].make(4, 1, cfg)


def _updates(algo: str, lambdas, n: int = 3):
    """``n`` updates on one batch, one compile (about 10 s on the 2-core CPU box)."""
    agent, batch = _agent(algo, lambdas), _batch()
    update = jax.jit(agent.update)
    key = jax.random.key(0)
    st = agent.init(key)
    for i in range(n):
        st, metrics = update(jax.random.fold_in(key, i), st, batch)
    return st, metrics


def _check_compressed(st, metrics):
    ratios = [float(c) for c in R.compression(st.actor)]
    assert ratios[0] == 0.0 and ratios[-1] == 0.0  # first and last layers untouched
    assert min(ratios[1:-1]) > 0.0
    assert float(metrics[R.COMPRESSION]) == pytest.approx(float(R.zero_share(st.actor)))
    for i in (1, 2):  # per-layer metrics of the middle layers
        assert float(metrics[f"{R.COMPRESSION}_layer{i}"]) == pytest.approx(ratios[i])
    assert f"{R.COMPRESSION}_layer0" not in metrics


@pytest.mark.parametrize("algo", ["lac", "lddpg"])
def test_metrics_name_the_compression_only_when_on(algo):
    """Traced, not compiled: at (0, 0) no compression metric (the prox is not in the
    program), at (40, 0) the pooled and per-middle-layer ones."""
    batch = _batch()
    for lambdas, want in (((0.0, 0.0), set()), ((40.0, 0.0), {"", "_layer1", "_layer2"})):
        agent = _agent(algo, lambdas)
        st = jax.eval_shape(agent.init, jax.random.key(0))
        _, metrics = jax.eval_shape(agent.update, jax.random.key(1), st, batch)
        got = {k[len(R.COMPRESSION) :] for k in metrics if k.startswith(R.COMPRESSION)}
        assert got == want


@pytest.mark.heavy
def test_lac_group_lasso_compresses_after_a_few_updates():
    _check_compressed(*_updates("lac", (40.0, 0.0)))


@pytest.mark.heavy
def test_lddpg_group_lasso_compresses_after_a_few_updates():
    _check_compressed(*_updates("lddpg", (40.0, 0.0)))


@pytest.mark.heavy
@pytest.mark.parametrize("algo", ["lac", "lddpg"])
def test_no_zeros_at_lambda_zero(algo):
    st, metrics = _updates(algo, (0.0, 0.0))
    assert all(float(c) == 0.0 for c in R.compression(st.actor))
    assert not any(k.startswith(R.COMPRESSION) for k in metrics)


@pytest.mark.parametrize("algo", ["lac", "lddpg"])
def test_group_lasso_option_and_bad_values(algo):
    cfg_cls = MODULES[algo].Config
    base = cfg_cls(**TINY[algo])
    assert base.group_lasso == (0.0, 0.0)
    changes, _ = parse_sets(["group_lasso=0.5,0.25"], {"agent": base})
    assert changes["agent"]["group_lasso"] == (0.5, 0.25)
    for bad in ((-1.0, 0.0), (0.1,), (0.1, 0.2, 0.3), (float("nan"), 0.0)):
        with pytest.raises(ValueError, match=rf"{algo}\.Config\.group_lasso"):
            cfg_cls(**TINY[algo], group_lasso=bad)
