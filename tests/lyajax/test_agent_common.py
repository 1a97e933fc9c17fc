"""Shared config pieces of the agents: ``Hparams`` extension and ``common.float32_hparams``."""

import jax.numpy as jnp
import pytest

from lyajax.agents import cpo, ddpg, lac, lcpo, lddpg, lppo, lsac, ppo, sac, sppo, ssac
from lyajax.validation import check_widths


@pytest.mark.parametrize("module", [ppo, sppo, lppo, cpo, lcpo])
def test_on_policy_hparams_are_the_modules_own(module):
    hp = module.Config().hparams()
    assert type(hp) is module.Hparams
    assert all(x.dtype == jnp.float32 and x.shape == () for x in hp)
    assert [float(x) for x in hp] == pytest.approx(
        [getattr(module.Config(), f) for f in module.Hparams._fields]
    )


@pytest.mark.parametrize("module", [sppo, lppo])
def test_ppo_family_hparams_extend_ppo(module):
    # ppo.make_family reads PPO's fields from every family member's hparams
    n = len(ppo.Hparams._fields)
    assert module.Hparams._fields[:n] == ppo.Hparams._fields


def test_lcpo_hparams_are_cpo_less_threshold_plus_bound():
    base = tuple(f for f in cpo.Hparams._fields if f != "safety_threshold")
    assert lcpo.Hparams._fields == (*base, "alpha3_max")


@pytest.mark.parametrize(
    "module,owner",
    [(lac, "LACConfig"), (sac, "SACConfig"), (lsac, "LSACConfig"), (ssac, "SSACConfig")],
)
def test_target_entropy_none_needs_action_size(module, owner):
    cfg = module.Config(target_entropy=None)
    assert float(cfg.hparams(action_size=3).target_entropy) == -3.0
    with pytest.raises(ValueError, match=f"{owner}.hparams: target_entropy is None"):
        cfg.hparams()


@pytest.mark.parametrize("module", [ddpg, lddpg])
def test_ddpg_hparams_ignore_action_size(module):
    cfg = module.Config()
    assert cfg.hparams() == cfg.hparams(action_size=7)
    assert type(cfg.hparams()) is module.Hparams


@pytest.mark.parametrize("bad", [(0,), (), (64, 1.5), (True,), "64", None])
def test_one_width_validator(bad):
    with pytest.raises(ValueError, match=r"X.w = .* must be a non-empty tuple of ints >= 1"):
        check_widths("X", "w", bad)
    check_widths("X", "w", (64, 1))
