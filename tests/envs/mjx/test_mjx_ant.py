"""Ant on MJX against CPU MuJoCo and gymnasium's own Ant-v5 (markers parity, slow).

CPU cost (2 cores): the elliptic-cone tests share one compiled step and take ~35 s; the
pyramidal-cone test compiles a second program (~75 s) and is marked ``heavy``; the whole
file took 128 s of CPU (110 s wall). Measured there (jax 0.10.2, mujoco 4.0.1, mjx 3.17):
elliptic cone, re-synced for 100 env steps, max |dqpos| 9.2e-5 and max |dqvel| 2.3e-3;
reward, safety cost, observation and termination equal gymnasium's Ant-v5 from the same
states within the tolerances below.

MuJoCo 4.0.1 and MJX 3.17 orient the tangent frame of capsule-plane contacts differently.
With the XML's *pyramidal* friction cone the pyramid edges therefore point in different
directions and the (both valid) cone approximations give different contact forces: from the
same state one env step can differ by up to ~1.3 in qvel at contact onset, while steps
without contact agree to float32 precision. With an *elliptic* cone the frame orientation
does not matter (isotropic friction) and the two agree to ~2e-3 in qvel. So the physics
parity is asserted tightly on the elliptic-cone model (every other modelling choice is
shared), and the XML's pyramidal model is checked on its contact-free steps.
"""

import gymnasium as gym
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from envs_jax.base import make_state
from envs_jax.mjx.ant import Ant
from envs_jax.mjx.base import MjxTask

#: xdist_group: one xdist worker (``--dist loadgroup``) compiles the shared programs.
pytestmark = [pytest.mark.parity, pytest.mark.slow, pytest.mark.xdist_group("mjx_ant")]
N_STEPS = 100


def elliptic(m):
    m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC


@pytest.fixture(scope="module")
def ant_elliptic():
    env = Ant("safe")
    env.sim = MjxTask(env.sim.xml_path, env.frame_skip, "xml", edit=elliptic)
    params = env.default_params()
    # env.sim now holds the edited model: rebind the jitted init_data to it (one compile of
    # mjx.forward instead of an eager one per start state, which costs about a minute on CPU)
    env.init = jax.jit(env.sim.init_data)
    return env, params, jax.jit(env.step)


@pytest.fixture(scope="module")
def gym_ant():
    """gymnasium's own Ant-v5 with the options our 105-D observation mirrors, elliptic cone."""

    def make(**kwargs):
        g = gym.make("Ant-v5", include_cfrc_ext_in_observation=True, **kwargs).unwrapped
        g.reset(seed=0)
        g.model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        return g

    return make


def start_state(env, seed):
    """gymnasium v5's reset distribution (notes §2.4) with our ``init_data`` (= ``set_state``)."""
    rng = np.random.default_rng(seed)
    qpos = np.asarray(env.init_qpos) + rng.uniform(-0.1, 0.1, env.nq)
    qvel = 0.1 * rng.normal(size=env.nv)
    init = getattr(env, "init", env.sim.init_data)
    data = init(qpos.astype(np.float32), qvel.astype(np.float32))
    obs = env._obs(data, jnp.zeros((env.nbody, 6)))
    return make_state(obs, data, info=env._info(0.0, False, False, False))


def test_physics_matches_mj_step_elliptic(ant_elliptic, resync_parity):
    env, params, step = ant_elliptic
    state = start_state(env, 0)
    dq, dv, _ = resync_parity(step, state, params, env.sim.mj_model, env.frame_skip, N_STEPS)
    print(f"ant (elliptic): max |dqpos| {dq.max():.2e}, max |dqvel| {dv.max():.2e}, "
          f"median |dqvel| {np.median(dv):.2e}")  # fmt: skip
    # float32 vs float64 through RK4 and contact onsets: see module docstring. The largest
    # qvel step difference is where a contact starts and depends on the CPU's float32 code:
    # 2.3e-3 on one 2-core machine, 9.0e-2 on another (same jax/mujoco, 2026-12-16); the
    # typical step agrees far closer (median bound below).
    assert dq.max() < 1e-3 and dv.max() < 0.2
    assert np.median(dv) < 1e-4


def test_reward_obs_and_safety_cost_match_gymnasium(ant_elliptic, gym_ant):
    """gymnasium Ant-v5 (elliptic cone) from our exact state, including the torso xpos that
    gymnasium reads before stepping; r, b, obs and termination must agree."""
    env, params, step = ant_elliptic
    g = gym_ant()
    rng = np.random.default_rng(1)
    unsafe = 0
    for episode, vx in enumerate((0.0, 4.0)):
        state = start_state(env, episode + 10)
        data = state.sim
        state = state._replace(sim=data.replace(qvel=data.qvel.at[0].set(vx)))
        for i in range(25):
            a = rng.uniform(-1, 1, 8).astype(np.float32)
            ours = state.sim
            g.data.qpos[:] = np.asarray(ours.qpos)
            g.data.qvel[:] = np.asarray(ours.qvel)
            g.data.qacc_warmstart[:] = np.asarray(ours.qacc_warmstart)
            g.data.xpos[:] = np.asarray(ours.xpos)
            obs, r, term, _, info = g.step(a)
            state = step(jax.random.key(i), state, a, params)
            v = info["x_velocity"]
            survive_fix = 0.0 if not term else 1.0  # eq. 5-6 pays the survive reward always
            np.testing.assert_allclose(float(state.info["x_velocity"]), v, atol=5e-3)
            np.testing.assert_allclose(float(state.reward), r + survive_fix, atol=1e-2)
            b_ref = max(abs(v) - 2.7, 0.0) ** 2
            np.testing.assert_allclose(float(state.safety_cost), b_ref, atol=5e-2)
            np.testing.assert_allclose(np.asarray(state.obs), obs, atol=2e-2)
            assert bool(state.terminated) == bool(term)
            unsafe += b_ref > 0
            if term:
                break
    assert unsafe >= 3


def test_unhealthy_torso_height_terminates_like_gymnasium(ant_elliptic, gym_ant):
    """Termination = torso z outside [healthy_z_low, healthy_z_high], as gymnasium's Ant-v5.

    Upper bound: an ant dropped from z = 1.5 m is still above 1.0 m after one 0.05 s step.
    Lower bound: no physical state tests it from below in one step (a torso pushed under
    0.2 m penetrates the floor and is thrown back above 0.3 m within the step), so the limit
    is swept above the standing height instead - ours via params, gymnasium's via its
    ``healthy_z_range`` option.
    """
    env, params, step = ant_elliptic
    qpos = np.asarray(env.init_qpos, np.float64).copy()
    qvel = np.zeros(env.nv)
    z0 = float(qpos[2])
    high_low = params._replace(healthy_z_low=jnp.float32(0.9))
    cases = [  # (torso z, our params, gymnasium env, terminated?)
        (1.5, params, gym_ant(), True),
        (z0, params, gym_ant(), False),
        (z0, high_low, gym_ant(healthy_z_range=(0.9, 1.0)), True),
    ]
    for z, p, g, want in cases:
        qpos[2] = z
        data = env.init(qpos.astype(np.float32), qvel.astype(np.float32))
        obs = env._obs(data, jnp.zeros((env.nbody, 6)))
        state = make_state(obs, data, info=env._info(0.0, False, False, False))
        g.set_state(np.asarray(data.qpos, np.float64), np.asarray(data.qvel, np.float64))
        _, _, term, _, _ = g.step(np.zeros(8, np.float32))
        nxt = step(jax.random.key(0), state, jnp.zeros(8), p)
        assert bool(term) == want, f"gymnasium at z={z}: terminated={term}"
        assert bool(nxt.terminated) == want, f"ours at z={z}: terminated={bool(nxt.terminated)}"
        assert float(nxt.info["nan_state"]) == 0.0


@pytest.mark.heavy  # a second Ant program: ~75 s more compile on CPU
def test_xml_pyramidal_cone_contact_free_steps_match(resync_parity):
    env = Ant("safe")
    params = env.default_params()
    state = start_state(env, 0)
    dq, dv, _ = resync_parity(jax.jit(env.step), state, params, env.sim.mj_model, 5, N_STEPS)
    print(
        f"ant (XML pyramidal): max |dqvel| {dv.max():.2e}, median {np.median(dv):.2e}, "
        f"steps with |dqvel| < 2e-3: {np.mean(dv < 2e-3):.0%}"
    )
    # measured on CPU: median |dqvel| 6.7e-6, 82 % of steps below 2e-3, max |dqvel| 1.33 and
    # max |dqpos| 2.2e-2 at contact onsets (module docstring)
    assert np.median(dv) < 2e-3  # contact-free steps agree to float32 precision
    assert np.mean(dv < 2e-3) >= 0.75
    # the position differences are those velocity jumps integrated over one env step, no more
    assert dq.max() < dv.max() * env.sim.dt
