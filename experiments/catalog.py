"""The learning-curve experiments of the thesis, one :class:`~experiments.experiment.Experiment`
record each; every record has a thin entry module of its name
(``python -m experiments.<name> [--quick]``, see :mod:`experiments.learning`).

Settings not written here are the library defaults: the agent modules' loop configs with
the thesis budget of each env (:mod:`lyajax.thesis_budgets`: 6e5 env steps on CartPole, 1e6
on Point-Circle, Ant-Safe and Car, 1e7 on HalfCheetah-Safe and the Quadrotor; the command
line's parallel envs per seed on the MJX tasks), 10 seeds (``--seeds 0-9``).
"""

from __future__ import annotations

from experiments.experiment import Experiment
from experiments.learning import cmdp_runs, mdp_runs

LAC_METRICS = ("eval/cost", "eval/length")  # the MDP figures plot the cost, not a return
SIX_CMDP_CLAIM = (  # the MJX CMDP figures (Ant-Safe, HalfCheetah-Safe) make one claim
    "LSAC and LPPO converge to (almost) zero safety cost at a reasonable return, while "
    "SAC and PPO stay unsafe and SSAC/SPPO overshoot or swing (thesis Figs. {figs}; the "
    "overshoot is the thesis's reading of Fig. 5-19)."
)
CPO_CLAIM = (
    "LCPO keeps the safety cost low throughout training, while CPO's safety cost "
    "swings with its threshold (thesis Figs. {figs})."
)


def lac_vs_sac(
    name: str, env: str, alpha3_cost: float, steps: int | None, claim: str
) -> Experiment:
    """LAC (value and cost Lyapunov functions, Table 5-3's alpha3 of the cost one) vs SAC."""
    runs = mdp_runs(env, alpha3_cost=alpha3_cost, steps=steps)
    return Experiment(name=name, claim=claim, runs=runs, metrics=LAC_METRICS)


def six_cmdp(name: str, env: str, claim: str, extra: dict | None = None) -> Experiment:
    """LSAC, SSAC, SAC, LPPO, SPPO, PPO at Tables 5-1/5-2 settings (the library defaults),
    plus ``extra`` runs (a setting the thesis does not give, shown beside its default)."""
    return Experiment(name=name, claim=claim, runs=cmdp_runs(env) | (extra or {}))


#: LPPO with the two settings that made it safe on Point-Circle at small budgets
#: (``clip_lyapunov_ratio``, ``lagrange_lr`` 0.2; neither is in the thesis, see
#: :mod:`lyajax.agents.lppo`), with 16 envs x 64 steps and 16 minibatches per update.
LPPO_RECIPE = (
    "clip_lyapunov_ratio=True",
    "lagrange_lr=0.2",
    "num_minibatches=16",
    "num_envs=16",
    "unroll_length=64",
)
#: The thesis defaults with only the ratio clip, or only the multiplier rate, of the recipe
#: (which of the two settings stops the late collapse of the defaults on Point-Circle).
LPPO_CLIP_ONLY = ("clip_lyapunov_ratio=True",)
LPPO_RATE_ONLY = ("lagrange_lr=0.2",)
#: LSAC/SSAC with the original code's hidden activation (relu; §5-3-2 gives tanh), the one
#: setting that let them balance early on CartPole-Safe in short diagnostic runs
#: (experiments/RESULTS.md, CartPole-Safe off-policy section).
CODE_RELU = ("activation=relu",)
#: CODE_RELU with lambda's learning rate held (the others still decay to 0 over the run):
#: whether the decayed multiplier rate lets the safety cost climb late in a short run.
CODE_RELU_HELD_LAMBDA_LR = (*CODE_RELU, "decay_lagrange_lr=False")
#: CartPole-Safe's reward (eq. 5-2) divided by 10 through its two weights (the default
#: position weight 1 becomes 0.1, the angle weight 20 becomes 2), the thesis's tanh kept:
#: whether the reward's scale (a step ranges from about -180 to +20) is what keeps the
#: bounded tanh features slow. The safety cost is unchanged, so the constraint weighs ten
#: times more against the return than at the thesis scale.
REWARD_TENTH = ("env.reward_position_weight=0.1", "env.reward_angle_weight=2.0")
#: LPPO with the original code's multiplier: log lambda learned by the joint Adam, which
#: moves log lambda by up to about the learning rate per minibatch step while the
#: decrease-condition term keeps its sign, however small it is (the thesis's projected
#: ascent moves lambda in proportion to the term).
LPPO_CODE_MULTIPLIER = ("lagrange_update=log_adam",)


def lcpo_vs_cpo(name: str, env: str, figs: str) -> Experiment:
    """LCPO at its defaults vs CPO swept over the safety thresholds d = 0, 10, 50.

    The thesis tested "different threshold settings" for CPO without listing them; the
    original code's CPO configs use d = 0 and 10 (docs/notes.md §1.8), and a looser 50 is
    added so that the sweep spans strict to loose.
    """
    runs = {
        "lcpo": ("lcpo", env, (), None),
        "cpo": ("cpo", env, (), None, ("safety_threshold=0,10,50",)),
    }
    return Experiment(name=name, claim=CPO_CLAIM.format(figs=figs), runs=runs)


# Thesis Fig. 5-9, CartPole cost task: alpha3 = 1.0 value / 0.8 cost, H_t = -1, 6e5 env steps.
MDP_CARTPOLE = lac_vs_sac(
    "mdp_cartpole",
    "cartpole-cost",
    0.8,
    600_000,
    "LAC with the value Lyapunov function reaches the state-of-the-art cost with less "
    "variance than SAC; the cost Lyapunov function does worse (thesis Fig. 5-9).",
)
# Thesis Fig. 5-11, Quadrotor cost task: alpha3 = 0.1 value / 0.2 cost, H_t = -6. Known
# limit: the helix cannot be tracked for the full 2000 steps with the thesis action bounds
# (README "Environments").
MDP_QUADROTOR = lac_vs_sac(
    "mdp_quadrotor",
    "quadrotor-cost",
    0.2,
    None,
    "LAC reaches the state-of-the-art cost on the Quadrotor, with the value or the cost "
    "Lyapunov function (thesis Fig. 5-11).",
)
# Thesis section 5-1-7, Car: alpha3 = 0.8 value / 0.5 cost, H_t = -1, 600-step episodes
# (the thesis; the original code used 50, where the zero action collides only at step 57).
MDP_CAR = lac_vs_sac(
    "mdp_car",
    "car",
    0.5,
    None,
    "LAC learns to drive the car around the obstacle at a cost comparable to SAC "
    "(thesis section 5-1-7).",
)
# Thesis Fig. 5-10: the MJX FetchReach with the fingers' contacts (``fetch-reach-fingers``,
# the variant whose compile fits a GPU call; ``fetch-reach`` keeps every contact). Needs
# the ``gymnasium-robotics`` package for the robot model.
MDP_FETCH = lac_vs_sac(
    "mdp_fetch",
    "fetch-reach-fingers",
    0.1,
    None,
    "On FetchReach LAC converges quicker than SAC with less variance, with either "
    "Lyapunov function (thesis Fig. 5-10).",
)

# Thesis Figs. 5-12/5-13 (CartPole-Safe), 5-14/5-15 (Point-Circle), 5-22/5-23
# (Quadrotor-Safe), 5-16/5-17 (Ant-Safe, MJX) and 5-18/5-19 (HalfCheetah-Safe, MJX).
CMDP_CARTPOLE = six_cmdp(
    "cmdp_cartpole",
    "cartpole-safe",
    "LSAC converges to (almost) zero safety cost at a higher return than SSAC; SSAC "
    "fails to find a safe policy (thesis Figs. 5-12, 5-13).",
    extra={
        "lppo-recipe": ("lppo", "cartpole-safe", LPPO_RECIPE, None),
        "lppo-log-adam": ("lppo", "cartpole-safe", LPPO_CODE_MULTIPLIER, None),
        "lsac-relu": ("lsac", "cartpole-safe", CODE_RELU, None),
        "ssac-relu": ("ssac", "cartpole-safe", CODE_RELU, None),
        "lsac-relu-held-lambda-lr": ("lsac", "cartpole-safe", CODE_RELU_HELD_LAMBDA_LR, None),
        "ssac-relu-held-lambda-lr": ("ssac", "cartpole-safe", CODE_RELU_HELD_LAMBDA_LR, None),
        "lsac-reward-tenth": ("lsac", "cartpole-safe", REWARD_TENTH, None),
    },
)
CMDP_POINT_CIRCLE = six_cmdp(
    "cmdp_point_circle",
    "point-circle",
    "LSAC and LPPO converge to (almost) zero safety cost at a reasonable return; "
    "SAC and PPO stay unsafe (thesis Figs. 5-14, 5-15).",
    extra={
        "lppo-recipe": ("lppo", "point-circle", LPPO_RECIPE, None),
        "lppo-clip": ("lppo", "point-circle", LPPO_CLIP_ONLY, None),
        "lppo-rate": ("lppo", "point-circle", LPPO_RATE_ONLY, None),
    },
)
CMDP_QUADROTOR = six_cmdp(
    "cmdp_quadrotor",
    "quadrotor-safe",
    "LSAC keeps the safety cost near zero while SSAC and SPPO swing (thesis Figs. 5-22, 5-23).",
)
CMDP_ANT = six_cmdp("cmdp_ant", "ant-safe", SIX_CMDP_CLAIM.format(figs="5-16/5-17"))
CMDP_HALFCHEETAH = six_cmdp(
    "cmdp_halfcheetah",
    "halfcheetah-safe",
    SIX_CMDP_CLAIM.format(figs="5-18/5-19"),
    extra={"lppo-log-adam": ("lppo", "halfcheetah-safe", LPPO_CODE_MULTIPLIER, None)},
)

# Thesis Figs. 5-24/5-25 (Ant-Safe, MJX) and 5-26/5-27 (HalfCheetah-Safe, MJX).
CPO_ANT = lcpo_vs_cpo("cpo_ant", "ant-safe", "5-24/5-25")
CPO_HALFCHEETAH = lcpo_vs_cpo("cpo_halfcheetah", "halfcheetah-safe", "5-26/5-27")

# Thesis section 5-4, CartPole cost task: the value (alpha3 = 1.0), the cost (0.8) and the
# sum of the next N = 5 costs (0.8) as Lyapunov function, 6e5 env steps.
ABLATION_LYAPUNOV = Experiment(
    name="ablation_lyapunov",
    claim="The value function as Lyapunov function performs best in general but is hard to "
    "fit; the cost converges fast but is short-sighted (thesis sections 5-4, 5-6-1).",
    runs={
        "value": ("lac", "cartpole-cost", (), 600_000),
        "cost": ("lac", "cartpole-cost", ("lyapunov=cost", "alpha3=0.8"), 600_000),
        "horizon-5": (
            "lac",
            "cartpole-cost",
            ("lyapunov=horizon", "alpha3=0.8", "agent.horizon=5", "train.horizon=5"),
            600_000,
        ),
    },
    metrics=LAC_METRICS,
    shared={"value": "mdp_cartpole/lac-value", "cost": "mdp_cartpole/lac-cost"},
)
# Thesis section 5-5, CartPole cost task: alpha3 in {0.1, 0.3, 0.5, 0.8, 1.0} with the value
# Lyapunov function, 6e5 env steps: one swept program (``lyajax train --sweep alpha3=...``),
# every value x every seed vmapped.
ABLATION_ALPHA3 = Experiment(
    name="ablation_alpha3",
    claim="alpha3 sets how fast the energy must decrease and strongly affects performance; "
    "too small fails to stabilise, too large can be infeasible (thesis section 5-5).",
    runs={"lac": ("lac", "cartpole-cost", (), 600_000, ("alpha3=0.1,0.3,0.5,0.8,1.0",))},
    metrics=("eval/cost", "train/lagrange_multiplier"),
)
# Thesis Figs. 5-28/5-29: LSAC on CartPole-Safe with the safe set shrunk to |x| <= x_bar.
# x_bar in {0, 1, 2, 3, 4} m is the env's ``constraint_position`` (0 is approximated by
# 1e-3 m: the parameter must be positive); the safety cost starts at that position
# (``safety_margin=1``). One swept program over the five values; ``lsac-relu`` is the same
# with the original code's relu (see CODE_RELU).
XBAR = {"0": 1e-3, "1": 1.0, "2": 2.0, "3": 3.0, "4": 4.0}
XBAR_SWEEP = ("env.constraint_position=" + ",".join(f"{v:g}" for v in XBAR.values()),)
ABLATION_CONSTRAINT = Experiment(
    name="ablation_constraint",
    claim="As the safe set shrinks LSAC trades return for safety, and it fails (the pole "
    "falls at once) when only the origin is safe (thesis Figs. 5-28, 5-29).",
    runs={
        "lsac": ("lsac", "cartpole-safe", ("env.safety_margin=1",), None, XBAR_SWEEP),
        "lsac-relu": (
            "lsac",
            "cartpole-safe",
            ("env.safety_margin=1", *CODE_RELU),
            None,
            XBAR_SWEEP,
        ),
    },
)
