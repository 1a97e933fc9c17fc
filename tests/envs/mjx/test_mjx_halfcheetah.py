"""HalfCheetah on MJX against CPU MuJoCo and gymnasium's own HalfCheetah-v5 (marker parity).

Tolerances (float32 MJX vs float64 MuJoCo, re-synced every env step of 5 substeps): qpos
1e-4 and qvel 2e-3 absolute. A float32 step has ~1e-7 relative rounding; the Newton solve
and five substeps of stiff contact amplify this to the measured ~1e-5 (qpos) / ~1e-4 (qvel),
so the bounds leave a x10 margin while still catching any modelling difference (a wrong
frame_skip, ctrl mapping or solver option gives errors of order 1e-2 to 1). Measured (CPU,
jax 0.10.2, mujoco 4.0.1, mjx 3.17): qpos 5.7e-6, qvel 1.6e-4 over 100 re-synced steps.

CI: all of it runs by default (the cost-variant test compiles a second program: ~20 s).
"""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.base import make_state
from envs_jax.mjx.half_cheetah import HalfCheetah

#: xdist_group: one xdist worker (``--dist loadgroup``) compiles the shared programs.
pytestmark = [pytest.mark.parity, pytest.mark.xdist_group("mjx_halfcheetah")]
N_STEPS = 100


@pytest.fixture(scope="module")
def safe():
    env = HalfCheetah("safe")
    return env, env.default_params(), jax.jit(env.reset), jax.jit(env.step)


@pytest.fixture(scope="module")
def gym_cheetah():
    g = gym.make("HalfCheetah-v5").unwrapped
    g.reset(seed=0)
    return g


def fast_state(env, template, seed, vx):
    """A state with forward speed ``vx`` (like notes §2.5 ``recovery_init``).

    Only qpos and qvel are written, into the ``mjx.Data`` of ``template`` (a reset state):
    ``mjx.step`` recomputes every derived quantity from them and the HalfCheetah signals read
    nothing else, so the (eager, on CPU minutes-slow) ``mjx.forward`` of ``init_data`` is not
    needed.
    """
    rng = np.random.default_rng(seed)
    qpos = np.asarray(env.init_qpos) + rng.uniform(-0.1, 0.1, env.nq)
    qvel = 0.1 * rng.normal(size=env.nv)
    qvel[0] = vx
    data = template.sim.replace(
        qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32)
    )
    return make_state(env._obs(data), data, info=env._info(0.0, False, False, False))


def sync(g, state):
    """Put gymnasium's env at our state (its set_state runs mj_forward)."""
    g.set_state(np.asarray(state.sim.qpos, np.float64), np.asarray(state.sim.qvel, np.float64))


def test_physics_matches_mj_step(safe, resync_parity):
    env, params, reset, step = safe
    state = reset(jax.random.key(0), params)
    dq, dv, _ = resync_parity(step, state, params, env.sim.mj_model, env.frame_skip, N_STEPS)
    print(f"halfcheetah xml solver: max |dqpos| {dq.max():.2e}, max |dqvel| {dv.max():.2e}")
    assert dq.max() < 1e-4 and dv.max() < 2e-3


def test_reward_and_safety_cost_match_gymnasium(safe, gym_cheetah):
    """From the same states, our r and b equal gymnasium's reward and eq. 5-9 on its x_velocity."""
    env, params, reset, step = safe
    template = reset(jax.random.key(0), params)
    g = gym_cheetah
    rng = np.random.default_rng(1)
    checked_unsafe = 0
    for episode, vx in enumerate((0.0, 4.0, -4.5)):
        state = fast_state(env, template, episode, vx)
        for i in range(20):
            a = rng.uniform(-1, 1, 6).astype(np.float32)
            g.set_state(
                np.asarray(state.sim.qpos, np.float64), np.asarray(state.sim.qvel, np.float64)
            )
            obs, r, term, trunc, info = g.step(a)
            state = step(jax.random.key(i), state, a, params)
            v_ref = info["x_velocity"]
            b_ref = max(abs(v_ref) - 0.9 * 3, 0.0) ** 2
            np.testing.assert_allclose(float(state.info["x_velocity"]), v_ref, atol=2e-3)
            np.testing.assert_allclose(float(state.reward), r, atol=2e-3)
            np.testing.assert_allclose(float(state.safety_cost), b_ref, atol=2e-2)
            np.testing.assert_allclose(np.asarray(state.obs), obs, atol=2e-3)
            assert (
                float(state.info["violation"]) == float(abs(v_ref) > 3.0)
                or abs(abs(v_ref) - 3) < 1e-2
            )
            assert not term and not bool(state.terminated)
            checked_unsafe += b_ref > 0
    assert checked_unsafe >= 5  # the safety cost was exercised, not only its zero branch


def test_cost_variant_tracking_cost_and_thigh_termination(safe, gym_cheetah):
    """halfcheetah-cost: c = (v - 1)^2 with gymnasium's v; terminated iff |obs[2]| > pi/2."""
    env = HalfCheetah("cost")
    params = env.default_params()
    step = jax.jit(env.step)
    g = gym_cheetah
    rng = np.random.default_rng(2)
    template = safe[2](jax.random.key(0), safe[1])
    state = fast_state(env, template, 3, 2.0)
    for i in range(15):
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        sync(g, state)
        obs, _, _, _, info = g.step(a)
        state = step(jax.random.key(i), state, a, params)
        np.testing.assert_allclose(float(state.cost), (info["x_velocity"] - 1.0) ** 2, atol=1e-2)
        assert float(state.reward) == -float(state.cost)
        assert bool(state.terminated) == bool(abs(obs[2]) > np.pi / 2)
    # the rule fires: with the angle limit swept to 0 every step with obs[2] != 0 terminates
    strict = params._replace(max_thigh_angle=jnp.float32(0.0))
    nxt = step(jax.random.key(0), state, jnp.zeros(6), strict)
    assert bool(nxt.terminated) == bool(abs(float(nxt.obs[2])) > 0.0) and bool(nxt.terminated)


def _finite_tree(tree) -> bool:
    leaves = [np.asarray(x) for x in jax.tree.leaves(tree)]
    return all(np.all(np.isfinite(x)) for x in leaves if np.issubdtype(x.dtype, np.floating))


def test_exploding_physics_is_discarded_and_truncated_with_flags(safe):
    """qvel 1e30: a non-finite step keeps the previous data, truncates, nan_state = diverged = 1."""
    env, params, reset, step = safe
    state = reset(jax.random.key(0), params)
    data = state.sim.replace(qvel=jnp.full_like(state.sim.qvel, 1e30))
    state = state._replace(sim=data)
    nxt = step(jax.random.key(1), state, jnp.zeros(6), params)
    assert bool(nxt.truncated) and not bool(nxt.terminated)
    assert float(nxt.info["nan_state"]) == 1.0 and float(nxt.info["diverged"]) == 1.0
    assert _finite_tree(nxt.sim) and np.all(np.isfinite(np.asarray(nxt.obs)))
    assert float(nxt.reward) == 0.0 and float(nxt.safety_cost) == 0.0  # v = 0, zero action
    clean = step(jax.random.key(1), reset(jax.random.key(0), params), jnp.zeros(6), params)
    assert float(clean.info["nan_state"]) == 0.0 and float(clean.info["diverged"]) == 0.0
    assert not bool(clean.terminated) and not bool(clean.truncated)


def test_finite_blow_up_beyond_the_bound_is_flagged_diverged(safe):
    """A finite velocity above the model's bound (root pitch at 1.2 x pi / h): diverged, not NaN.

    At 1.5 x the bound the solver itself overflows to NaN on some CPUs (an AVX-512 AMD EPYC,
    jax 0.10.2, 2026-12-25; finite on the machine the test was written on): that is the
    NaN case of the test above, so this one stays at 1.2 x, finite on both."""
    env, params, reset, step = safe
    state = reset(jax.random.key(0), params)
    bound = env.sim.qvel_bound
    qvel = np.zeros(env.nv, np.float32)
    qvel[2] = 1.2 * bound[2]  # rooty, a hinge: 377 rad/s
    state = state._replace(sim=state.sim.replace(qvel=jnp.asarray(qvel)))
    nxt = step(jax.random.key(1), state, jnp.zeros(6), params)
    assert float(nxt.info["diverged"]) == 1.0 and float(nxt.info["nan_state"]) == 0.0
    assert bool(nxt.truncated) and not bool(nxt.terminated)
    np.testing.assert_array_equal(np.asarray(nxt.obs), np.asarray(env._obs(state.sim)))  # kept


def test_trainer_transitions_never_exceed_the_bound(safe):
    """Through the trainers' ``env_step`` (auto-reset), from states that blow up: every stored
    transition has finite reward / costs, |qvel| of next_obs within the bound, and ends."""
    from lyajax.rollout import env_step

    env, params, reset, step = safe
    stepper = type("JitEnv", (), {"step": staticmethod(step), "reset": staticmethod(reset)})
    bound = env.sim.qvel_bound
    fresh = reset(jax.random.key(9), params)
    rng = np.random.default_rng(0)
    flagged = 0
    for i, scale in enumerate((0.5, 0.9, 1e3, 1e30)):
        qvel = scale * bound * rng.choice([-1.0, 1.0], env.nv)
        state = fresh._replace(sim=fresh.sim.replace(qvel=jnp.asarray(qvel, jnp.float32)))
        state = state._replace(obs=env._obs(state.sim))
        _, tr, nxt = env_step(stepper, params, jax.random.key(i), state, jnp.ones(6), fresh)
        next_qvel = np.abs(np.asarray(tr.next_obs)[env.nq - 1 :])
        in_bound = float(scale) <= 1.0
        assert np.all(np.isfinite([tr.reward, tr.cost, tr.safety_cost]))
        assert abs(float(tr.reward)) < 1e3 and float(tr.safety_cost) < 1e6
        if in_bound:  # a state that passed the check is what the learner sees again
            assert np.all(next_qvel <= bound)
        flagged += float(nxt.info["diverged"])
        assert float(tr.truncated) == float(nxt.info["diverged"])
    assert flagged == 4


def test_fast_solver_drift(safe, resync_parity):
    """halfcheetah-safe-fast (Newton, 2 iterations, 4 line-search steps) vs the XML solver on CPU.

    The start state is the XML-solver env's reset from the same key (the module's ``safe``
    program): both resets draw the same qpos and qvel, and ``mjx.step`` recomputes all else
    from those and the warm start, so the per-step differences are bit-identical to starting
    from the fast env's own reset, without compiling that second reset program (the fast
    env's reset is compiled and checked in test_contract.py and test_gymnasium_adapter.py)."""
    env = HalfCheetah("safe", "fast")
    params = env.default_params()
    state = safe[2](jax.random.key(0), params)
    import mujoco

    ref_model = mujoco.MjModel.from_xml_path(env.sim.xml_path)  # the XML's own solver
    dq, dv, _ = resync_parity(jax.jit(env.step), state, params, ref_model, 5, N_STEPS)
    print(
        f"halfcheetah fast solver drift per env step: qpos max {dq.max():.2e} "
        f"median {np.median(dq):.2e}; qvel max {dv.max():.2e} median {np.median(dv):.2e}"
    )
    # measured on CPU (jax 0.10.2): steps without contact changes agree to float32 noise
    # (median |dqpos| ~1e-7); steps with contact changes drift further. At 1 Newton
    # iteration (the variant until 2026-12-17): up to ~0.13 in qpos on one 2-core machine and
    # 0.70 on another (same versions, other CPU, 2026-12-16); at 2 iterations: 0.24 (max
    # |dqvel| 6.0, median 6.6e-6) on the first machine, 2026-12-17. The few solver
    # iterations amplify last-bit differences at contact changes.
    assert np.median(dq) < 1e-4
    assert dq.max() < 1.5


def test_render_smoke(safe, tmp_path):
    from envs_jax.mjx.render import env_fps, render_rollout, save_video

    env, params, reset, step = safe
    state = reset(jax.random.key(0), params)
    qpos = [np.asarray(state.sim.qpos)]
    for i in range(3):
        state = step(jax.random.key(i), state, jnp.ones(6), params)
        qpos.append(np.asarray(state.sim.qpos))
    frames = render_rollout(env, qpos, width=64, height=48)
    assert frames.shape == (4, 48, 64, 3) and frames.dtype == np.uint8
    assert frames.std() > 1.0  # not a blank image
    path = save_video(frames, str(tmp_path / "cheetah.gif"), fps=env_fps(env))
    assert (tmp_path / "cheetah.gif").stat().st_size > 100 and path.endswith(".gif")
    with pytest.raises(ValueError, match="qpos must have shape"):
        render_rollout(env, np.zeros((2, 3)))


@pytest.mark.heavy  # a second HalfCheetah program: 19 s more compile on an idle 2-core CPU
def test_model_edited_to_explode_never_hands_out_a_value_above_the_bound():
    """Actuator gears x 1000 (120 kN m at the back thigh): the physics blows up within a few
    random-action steps; every step is either flagged and discarded or within the bound."""
    from envs_jax.mjx.base import MjxTask

    env = HalfCheetah("safe", "fast")
    env.sim = MjxTask(env.sim.xml_path, env.frame_skip, "fast", edit=_scale_gears)
    params = env.default_params()
    bound = env.sim.qvel_bound

    @jax.jit
    def rollout(key):
        def one(state, k):
            k_a, k_s = jax.random.split(k)
            nxt = env.step(k_s, state, jax.random.uniform(k_a, (6,), minval=-1, maxval=1), params)
            stats = (nxt.info["diverged"], jnp.max(jnp.abs(nxt.sim.qvel) / bound), nxt.reward)
            return nxt, stats

        return jax.lax.scan(one, env.reset(key, params), jax.random.split(key, 20))[1]

    diverged, ratio, reward = (np.asarray(x) for x in rollout(jax.random.key(0)))
    assert diverged.sum() >= 1  # it did explode, and the guard saw it
    assert np.all(ratio <= 1.0) and np.all(np.isfinite(reward)) and np.all(np.abs(reward) < 1e3)


def _scale_gears(m):
    m.actuator_gear[:, 0] *= 1000.0
