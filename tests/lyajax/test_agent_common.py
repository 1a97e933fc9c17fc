"""Shared config pieces of the agents: ``Hparams`` derived from the traced fields
(:mod:`lyajax.hparams`), the SAC-family bases, the one width validator."""

import dataclasses

import jax.numpy as jnp
import pytest

from lyajax.agents import common as C
from lyajax.agents import cpo, ddpg, lac, lcpo, lddpg, lppo, lsac, ppo, sac, sppo, ssac
from lyajax.hparams import Traced, hparams_type, static, traced, traced_names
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
    [(lac, "lac.Config"), (sac, "sac.Config"), (lsac, "lsac.Config"), (ssac, "ssac.Config")],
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


ALL = [cpo, ddpg, lac, lcpo, lddpg, lppo, lsac, ppo, sac, sppo, ssac]


@pytest.mark.parametrize("module", ALL)
def test_hparams_are_the_traced_fields_declared_once(module):
    # Hparams is derived from the Config's traced marks: same names, same order, and a
    # field is never also declared on Hparams by hand
    assert module.Hparams is hparams_type(module.Config)
    assert module.Hparams._fields == traced_names(module.Config)
    assert set(module.Hparams._fields) <= {f.name for f in dataclasses.fields(module.Config)}


@pytest.mark.parametrize("module", [sac, lac, lsac, ssac])
def test_sac_family_shares_one_base_and_its_checks(module):
    assert issubclass(module.Config, C.SACFamilyConfig)
    for name in ("lr_actor", "lr_alpha", "gamma", "tau", "alpha_init"):
        assert name in module.Hparams._fields
    with pytest.raises(ValueError, match=rf"{module.__name__.split('.')[-1]}\.Config\.tau = 0"):
        module.Config(tau=0.0)
    with pytest.raises(ValueError, match=r"\.Config\.lr_alpha = 2"):
        module.Config(lr_alpha=2.0)


def test_a_redeclared_field_keeps_its_mark_and_static_removes_it():
    @dataclasses.dataclass(frozen=True, kw_only=True)
    class Base(Traced):
        width: int = 3
        lr: float = traced(0.1)
        beta: float = traced(0.5)

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class Child(Base):
        lr: float = 0.2  # a new default, still traced
        beta: float = static(0.5)
        gamma: float = traced(0.9)

    assert traced_names(Base) == ("lr", "beta")
    assert traced_names(Child) == ("lr", "gamma")
    hp = Child().hparams()
    assert type(hp).__name__ == "Hparams" and hp._fields == ("lr", "gamma")
    assert (float(hp.lr), hp.lr.dtype) == (pytest.approx(0.2), jnp.float32)


def test_no_agent_imports_another_agents_private_helpers():
    import pathlib
    import re

    for path in pathlib.Path(C.__file__).parent.glob("*.py"):
        text = path.read_text()
        aliases = re.findall(r"from lyajax\.agents import (\w+) as (\w+)", text)
        plain = re.findall(r"from lyajax\.agents import ([\w, ]+)$", text, re.M)
        aliases += [(m, m) for m in plain]
        for _, alias in aliases:
            for name in alias.split(", "):
                assert not re.search(rf"\b{name}\._[a-z]", text), (path.name, name)
