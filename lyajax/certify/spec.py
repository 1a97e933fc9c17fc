"""Which function of a trained agent is its Lyapunov candidate, and which theorem it serves.

A :class:`LyapunovSpec` tells the certificate, for one algorithm, how to read L(s) off an
agent state, which cost signal enters the decrease condition and whether the condition is
the MSS one (thesis Theorem 1, eq. A-4: every visited state, task cost c) or the UUB one
(Theorem 3, eq. A-9: only on the edge set Delta = {b >= eta}, safety cost b).

State-action critics L_c(s, a) (LAC, LSAC, LDDPG) give L(s) = L_c(s, pi(s)) with the
policy's action (``L(s) = E_pi L_c(s, a)``, thesis §4-1-1); LPPO's L is a state function
of the normalised observation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class LyapunovSpec(NamedTuple):
    """How to certify one algorithm.

    Attributes:
        algo: algorithm name.
        mode: ``"mss"`` (Theorem 1, eq. A-4) or ``"uub"`` (Theorem 3, eq. A-9).
        signal: the EnvState field in the decrease condition (``"cost"`` or ``"safety_cost"``).
        lyapunov: ``lyapunov(agent_state, obs [obs], action [act]) -> []``.
        alpha3: ``alpha3(agent_state) -> []``, the decrease rate the agent was trained with.
        gamma: ``gamma(agent_state) -> []``, its discount (bound A-7).
        horizon: N when L is trained towards an N-step cost sum (LAC ``lyapunov=horizon``),
            else 0; N > 0 adds :func:`lyajax.certify.stats.horizon_sum_check` per seed.
    """

    algo: str
    mode: str
    signal: str
    lyapunov: Callable[[Any, jax.Array, jax.Array], jax.Array]
    alpha3: Callable[[Any], jax.Array]
    gamma: Callable[[Any], jax.Array]
    horizon: int = 0


def _state_action(field: str, cfg: Any) -> Callable:
    from lyajax.agents import common as C

    def lyapunov(st, obs, action):
        return C.lyapunov_apply(getattr(st, field), obs, action, cfg.activation, cfg.head)

    return lyapunov


def _lppo(cfg: Any) -> Callable:
    from lyajax.agents import lppo
    from lyajax.agents import onpolicy_common as OC

    def lyapunov(st, obs, action):
        del action  # LPPO's L is a function of the state only
        norm = OC.normalize_obs(st.obs_stats, obs, cfg.normalize_obs)
        return lppo.lyapunov_values(st.params, norm, cfg)

    return lyapunov


def _hp(name: str) -> Callable:
    return lambda st: jnp.asarray(getattr(st.hparams, name), jnp.float32)


#: algorithm -> (mode, cost signal, builder of the L function from the agent config).
_TABLE = {
    "lac": ("mss", "cost", lambda cfg: _state_action("lyapunov", cfg)),
    "lsac": ("uub", "safety_cost", lambda cfg: _state_action("safety_critic", cfg)),
    "lddpg": ("uub", "safety_cost", lambda cfg: _state_action("lyapunov", cfg)),
    "lppo": ("uub", "safety_cost", _lppo),
}
SUPPORTED = tuple(_TABLE)


def check_supported(algo: str) -> None:
    """``ValueError`` naming the supported algorithms unless ``algo`` is one of them."""
    if algo not in _TABLE:
        raise ValueError(
            f"algorithm {algo!r} has no Lyapunov critic to certify; supported: "
            f"{', '.join(SUPPORTED)}"
        )


def lyapunov_spec(algo: str, agent_config: Any) -> LyapunovSpec:
    """The :class:`LyapunovSpec` of ``algo`` built with its agent config.

    Raises:
        ValueError: ``algo`` has no Lyapunov critic (the message lists those that do).
    """
    check_supported(algo)
    mode, signal, build = _TABLE[algo]
    if algo == "lppo":
        alpha3 = lambda st: jnp.asarray(st.duals["alpha3"], jnp.float32)  # adaptive (eq. 4-13)
    else:
        alpha3 = _hp("alpha3")
    horizon = int(agent_config.horizon) if getattr(agent_config, "lyapunov", "") == "horizon" else 0
    return LyapunovSpec(algo, mode, signal, build(agent_config), alpha3, _hp("gamma"), horizon)
