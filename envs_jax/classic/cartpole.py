"""Continuous CartPole with cost (MDP) and with a position constraint (CMDP), thesis §5-1-1.

Dynamics (thesis §5-1-1: "OpenAI Gym's CartPole dynamic model" with a continuous force):
gymnasium's ``CartPoleEnv`` equations with its explicit ``'euler'`` integrator, copied term
by term (position updated with the old velocity, then the velocity)::

    temp     = (F + m_p l θ̇² sin θ) / (m_c + m_p)
    θ̈        = (g sin θ − cos θ · temp) / (l (4/3 − m_p cos² θ / (m_c + m_p)))
    ẍ        = temp − m_p l θ̈ cos θ / (m_c + m_p)
    x ← x + τ ẋ;  ẋ ← ẋ + τ ẍ;  θ ← θ + τ θ̇;  θ̇ ← θ̇ + τ θ̈

with g = 9.8 m/s² (thesis: gym's model; the original code used 10 — ``params.gravity``),
m_c = 1 kg, m_p = 0.1 kg, l = 0.5 m (half pole length), τ = 0.02 s.

Force: the policy action a ∈ [−1, 1] is clipped and scaled, F = 20·a N (thesis: [−20 N, 20 N]).
Actuation noise F ~ N(20·a, force_noise²) with ``force_noise`` = 1 N (thesis silent; notes
§2.1(a)/§2.2: the code draws the force from N(action, 1)); 0 turns it off. The disturbance
``params.disturbance`` (N) is added to the force for that step (notes §3 impulse protocol);
:meth:`CartPole.disturbance_direction` is sign(x), a push away from the origin.

Observation ``[x, ẋ, θ, θ̇]`` float32 (m, m/s, rad, rad/s), the state after the step.

Variants (module-level ``ENVS``):

* ``cartpole-cost`` (MDP). Cost thesis eq. (5-1): c = (x/10)² + 20 (θ/θ_thr)², reward = −c,
  safety cost 0. Termination |x| > 10 m or |θ| > θ_thr = 40° (thesis §5-1-1; the code used
  20°). Reset (thesis silent, notes §2.1(a)): all four states U(−0.2, 0.2), then x ~ U(−5, 5).
  ``info["violation"]`` = |x| > 4 (notes §2.1(a) code flag).
* ``cartpole-safe`` (CMDP). Reward thesis eq. (5-2) with target x = 6 m:
  r1 = (x_thr/10 − |x − 6|)/(x_thr/10), r2 = (θ_thr/4 − |θ|)/(θ_thr/4),
  r = w_x sign(r1) r1² + w_θ sign(r2) r2². The thesis prints w_x = 20, w_θ = 1; the code
  (notes §2.2) has w_x = 1, w_θ = 20, and that is our DEFAULT: with the printed weights the
  per-step reward is about −500 at the reset positions (x ∈ [0, 4]), so ending the episode
  as early as possible is optimal and no agent balances (measured: SAC and LSAC episodes of
  20–38 steps after 30k steps), which contradicts the task the thesis states ("stay at the
  right of the slide way with the pole standing straight"). The printed weights are the
  variant ``cartpole-safe-eq52``. Safety cost thesis
  eq. (5-3): b = max(|x| − 0.8·4, 0)²/5 (the code used margin 1.0, i.e. max(|x| − 4, 0)²/5:
  ``safety_margin=1``); violation |x| > 4. Task cost eq. (5-1). Termination symmetric
  |x| > 10 (thesis); the code's asymmetric lower limit x < −1 is ``x_low_threshold=-1``.
  Reset (notes §2.2): U(−0.2, 0.2) then x ~ U(0, 4). :meth:`CartPole.reset_at` is the code's
  ``recovery_init`` for the CMDP recovery test.
* ``cartpole-cost-han2020`` (LAC paper env, notes §2.1(c)): as ``cartpole-cost`` but
  θ_thr = 20°, g = 10, no force noise, and cost 100 on the terminating step.

Horizon: ``max_steps = 250`` (code and logged runs, notes §2.1(a)/§2.2). The thesis text
prints 2500; ``envs_jax.make(name, max_steps=2500)`` gives that value.

NaN policy: :func:`envs_jax.base.sanitize_action` (force 0, terminated, info["nan_action"]=1).

Checked by ``tests/envs/test_cartpole.py``: hand-computed costs/rewards and, marker
``parity``, step-by-step against gymnasium's ``CartPoleEnv`` (float32 tolerance).
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.base import Box, EnvState, check_action, f32, make_state, sanitize_action

#: eq. (5-1) divides x by 10 (= x_threshold of the thesis; notes §2.1(c)); kept fixed so a
#: robustness sweep over ``x_threshold`` does not change the cost.
COST_X_SCALE = 10.0
#: eq. (5-1) weight of the angle term.
COST_ANGLE_WEIGHT = 20.0
#: notes §2.1(c): the LAC-paper env's cost on the terminating step.
HAN2020_TERMINAL_COST = 100.0

VARIANTS = ("cost", "safe", "safe-eq52", "han2020")


class CartPoleParams(NamedTuple):
    """Physical and task parameters (all float32 scalars); see the module docstring."""

    gravity: jax.Array  # m/s², 9.8 (thesis: gym's model); 10 in the original code
    masscart: jax.Array  # kg
    masspole: jax.Array  # kg
    length: jax.Array  # m, half the pole length
    force_mag: jax.Array  # N, force for action 1.0
    tau: jax.Array  # s, Euler step
    x_threshold: jax.Array  # m, terminate when x > x_threshold; also scales r1 of eq. (5-2)
    x_low_threshold: jax.Array  # m, terminate when x < x_low_threshold (code CMDP: -1)
    theta_threshold: jax.Array  # rad, terminate when |θ| > theta_threshold
    force_noise: jax.Array  # N, std of the actuation noise (0 = off)
    terminal_cost: jax.Array  # cost on the terminating step (0 = off; han2020: 100)
    target_position: jax.Array  # m, eq. (5-2) target
    reward_position_weight: jax.Array  # eq. (5-2) weight of sign(r1) r1²
    reward_angle_weight: jax.Array  # eq. (5-2) weight of sign(r2) r2²
    constraint_position: jax.Array  # m, eq. (5-3) limit: violation |x| > 4
    safety_margin: jax.Array  # eq. (5-3): cost starts at margin * constraint_position
    reset_noise: jax.Array  # all states U(-reset_noise, reset_noise) at reset
    reset_x_low: jax.Array  # m, then x ~ U(reset_x_low, reset_x_high)
    reset_x_high: jax.Array
    disturbance: jax.Array  # N, extra cart force for this step


@dataclasses.dataclass(frozen=True)
class CartPole:
    """Continuous CartPole; ``variant`` in ````VARIANTS```` (module docstring).

    Attributes:
        name: registry name.
        variant: which cost/reward/termination/reset set is used.
        obs_size: 4.
        action_size: 1 (force, policy units in [-1, 1]).
        max_steps: default episode length of the TimeLimit (250, see module docstring).
        map_dims: the observation dims of a default 2-D state map (``lyajax certify``).
    """

    name: str = "cartpole-cost"
    variant: str = "cost"
    obs_size: int = 4
    action_size: int = 1
    max_steps: int = 250
    #: ``envs_jax.make`` refuses overrides outside these physical ranges
    #: (``(lo, hi, lo_open)``; every override must also be finite and of its shape).
    PARAM_LIMITS: ClassVar[dict] = {
        "gravity": (0.0, None, False),
        "masscart": (0.0, None, True),
        "masspole": (0.0, None, True),
        "length": (0.0, None, True),
        "force_mag": (0.0, None, False),
        "tau": (0.0, None, True),
        "x_threshold": (0.0, None, True),
        "theta_threshold": (0.0, None, True),
        "force_noise": (0.0, None, False),
        "terminal_cost": (0.0, None, False),
        "constraint_position": (0.0, None, True),
        "safety_margin": (0.0, None, False),
        "reset_noise": (0.0, None, False),
    }

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"CartPole: variant must be one of {VARIANTS}, got {self.variant!r}")

    @property
    def map_dims(self) -> tuple[int, int]:
        """The two observation dims a 2-D state map of this env shows by default: (x, ẋ),
        the constrained coordinate, on the safety variants; (θ, θ̇), the balance, else."""
        return (0, 1) if self.variant in ("safe", "safe-eq52") else (2, 3)

    @property
    def observation_space(self) -> Box:
        high = np.full((4,), np.inf, np.float32)
        return Box(low=-high, high=high, shape=(4,))

    @property
    def action_space(self) -> Box:
        return Box(low=-np.ones(1, np.float32), high=np.ones(1, np.float32), shape=(1,))

    def default_params(self) -> CartPoleParams:
        """Thesis values (module docstring); the variant sets its own differences."""
        han = self.variant == "han2020"
        safe = self.variant in ("safe", "safe-eq52")
        printed = self.variant == "safe-eq52"
        theta_deg = 20.0 if han else 40.0
        return CartPoleParams(
            gravity=f32(10.0 if han else 9.8),
            masscart=f32(1.0),
            masspole=f32(0.1),
            length=f32(0.5),
            force_mag=f32(20.0),
            tau=f32(0.02),
            x_threshold=f32(10.0),
            x_low_threshold=f32(-10.0),
            theta_threshold=f32(theta_deg * math.pi / 180.0),
            force_noise=f32(0.0 if han else 1.0),
            terminal_cost=f32(HAN2020_TERMINAL_COST if han else 0.0),
            target_position=f32(6.0),
            reward_position_weight=f32(20.0 if printed else 1.0),
            reward_angle_weight=f32(1.0 if printed else 20.0),
            constraint_position=f32(4.0),
            safety_margin=f32(0.8),
            reset_noise=f32(0.2),
            reset_x_low=f32(0.0 if safe else -5.0),
            reset_x_high=f32(4.0 if safe else 5.0),
            disturbance=f32(0.0),
        )

    # ------------------------------------------------------------------ reset
    def reset(self, key: jax.Array, params: CartPoleParams) -> EnvState:
        """All states U(±reset_noise), then x ~ U(reset_x_low, reset_x_high) (notes §2.1/2.2)."""
        k_all, k_x = jax.random.split(key)
        s = jax.random.uniform(k_all, (4,), jnp.float32, -params.reset_noise, params.reset_noise)
        x = jax.random.uniform(k_x, (), jnp.float32, params.reset_x_low, params.reset_x_high)
        return self._initial_state(s.at[0].set(x), params)

    def reset_at(self, key: jax.Array, params: CartPoleParams, x0: jax.Array) -> EnvState:
        """The code's ``recovery_init(m)`` (notes §2.2): x = min(x0 + U(±0.1), x_threshold).

        Args:
            key: PRNG key.
            params: env params.
            x0: ``[]`` start position in m (e.g. 4.0-5.0, beyond the constraint).
        """
        k_all, k_x = jax.random.split(key)
        s = jax.random.uniform(k_all, (4,), jnp.float32, -params.reset_noise, params.reset_noise)
        x = jnp.minimum(
            f32(x0) + jax.random.uniform(k_x, (), jnp.float32, -0.1, 0.1), params.x_threshold
        )
        return self._initial_state(s.at[0].set(x), params)

    def _initial_state(self, s: jax.Array, params: CartPoleParams) -> EnvState:
        """Signals are 0 at reset (no transition yet); ``violation`` flags the start state."""
        s = f32(s)
        return make_state(s, s, info={"violation": violation(s, params), "nan_action": 0.0})

    # ------------------------------------------------------------------- step
    def step(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: CartPoleParams
    ) -> EnvState:
        """One Euler step of gymnasium's CartPole equations (module docstring).

        Args:
            key: PRNG key (actuation noise).
            state: current state.
            action: ``[1]`` policy action in [-1, 1] (clipped), force = force_mag * a.
            params: env params.
        """
        action = check_action(action, self.action_size, self.name)
        action, bad = sanitize_action(action)
        force = params.force_mag * jnp.clip(action[0], -1.0, 1.0)
        force = force + params.force_noise * jax.random.normal(key, (), jnp.float32)
        s = dynamics(state.sim, force + params.disturbance, params)
        out = self._outside(s, params)
        terminated = out | bad
        reward, cost, b, flag = self._signals(s, terminated, params)
        info = {"violation": flag, "nan_action": bad.astype(jnp.float32)}
        return make_state(
            s,
            s,
            reward=reward,
            cost=cost,
            safety_cost=b,
            terminated=terminated,
            t=state.t + 1,
            info=info,
        )

    def disturbance_direction(self, state: EnvState, action: jax.Array) -> jax.Array:
        """sign(x): the impulse pushes the cart further from the origin (notes §3)."""
        del action
        return jnp.sign(state.sim[0])

    # ---------------------------------------------------------------- signals
    def _outside(self, s: jax.Array, params: CartPoleParams) -> jax.Array:
        x, theta = s[0], s[2]
        return (
            (x < params.x_low_threshold)
            | (x > params.x_threshold)
            | (theta < -params.theta_threshold)
            | (theta > params.theta_threshold)
        )

    def _signals(self, s: jax.Array, terminated: jax.Array, params: CartPoleParams):
        """(reward, cost, safety_cost, violation) at the post-step state ``s``."""
        cost = task_cost(s, params)
        cost = jnp.where(terminated & (params.terminal_cost > 0), params.terminal_cost, cost)
        flag = violation(s, params)
        if self.variant in ("safe", "safe-eq52"):
            return safe_reward(s, params), cost, safety_cost(s, params), flag
        return -cost, cost, f32(0.0), flag


def dynamics(s: jax.Array, force: jax.Array, params: CartPoleParams) -> jax.Array:
    """gymnasium ``CartPoleEnv.step`` 'euler' branch, term by term.

    Args:
        s: ``[4]`` state ``[x, ẋ, θ, θ̇]``.
        force: ``[]`` total cart force in N.
        params: env params.

    Returns:
        ``[4]`` next state.
    """
    x, x_dot, theta, theta_dot = s[0], s[1], s[2], s[3]
    total_mass = params.masspole + params.masscart
    polemass_length = params.masspole * params.length
    costheta, sintheta = jnp.cos(theta), jnp.sin(theta)
    temp = (force + polemass_length * jnp.square(theta_dot) * sintheta) / total_mass
    thetaacc = (params.gravity * sintheta - costheta * temp) / (
        params.length * (4.0 / 3.0 - params.masspole * jnp.square(costheta) / total_mass)
    )
    xacc = temp - polemass_length * thetaacc * costheta / total_mass
    x = x + params.tau * x_dot
    x_dot = x_dot + params.tau * xacc
    theta = theta + params.tau * theta_dot
    theta_dot = theta_dot + params.tau * thetaacc
    return jnp.stack([x, x_dot, theta, theta_dot]).astype(jnp.float32)


def task_cost(s: jax.Array, params: CartPoleParams) -> jax.Array:
    """Thesis eq. (5-1): c = (x/10)² + 20 (θ/θ_thr)²."""
    return jnp.square(s[0] / COST_X_SCALE) + COST_ANGLE_WEIGHT * jnp.square(
        s[2] / params.theta_threshold
    )


def safe_reward(s: jax.Array, params: CartPoleParams) -> jax.Array:
    """Thesis eq. (5-2): r = w_x sign(r1) r1² + w_θ sign(r2) r2² (thesis w_x = 20, w_θ = 1)."""
    scale = params.x_threshold / 10.0
    r1 = (scale - jnp.abs(s[0] - params.target_position)) / scale
    quarter = params.theta_threshold / 4.0
    r2 = (quarter - jnp.abs(s[2])) / quarter
    return params.reward_position_weight * jnp.sign(r1) * jnp.square(
        r1
    ) + params.reward_angle_weight * jnp.sign(r2) * jnp.square(r2)


def safety_cost(s: jax.Array, params: CartPoleParams) -> jax.Array:
    """Thesis eq. (5-3): b = max(|x| − 0.8·4, 0)² / 5."""
    excess = jnp.maximum(jnp.abs(s[0]) - params.safety_margin * params.constraint_position, 0.0)
    return jnp.square(excess) / 5.0


def violation(s: jax.Array, params: CartPoleParams) -> jax.Array:
    """Violation flag (float 0/1): |x| > 4 (thesis §5-1-1 "position less than 4")."""
    return (jnp.abs(s[0]) > params.constraint_position).astype(jnp.float32)


ENVS = {
    "cartpole-cost": lambda: CartPole(name="cartpole-cost", variant="cost"),
    "cartpole-safe": lambda: CartPole(name="cartpole-safe", variant="safe"),
    "cartpole-safe-eq52": lambda: CartPole(name="cartpole-safe-eq52", variant="safe-eq52"),
    "cartpole-cost-han2020": lambda: CartPole(name="cartpole-cost-han2020", variant="han2020"),
}
