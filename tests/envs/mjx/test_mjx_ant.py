"""Ant on MJX against CPU MuJoCo and gymnasium's own Ant-v5 (markers parity, slow).

MuJoCo 4.0.1 and MJX 3.17 orient the tangent frame of capsule-plane contacts differently.
With the XML's *pyramidal* friction cone the pyramid edges therefore point in different
directions and the (both valid) cone approximations give different contact forces: from the
same state one env step can differ by up to ~0.5 in qvel at contact onset, while steps
without contact agree to float32 precision. With an *elliptic* cone the frame orientation
does not matter (isotropic friction) and the two agree to ~1e-3 in qvel. So the physics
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

pytestmark = [pytest.mark.parity, pytest.mark.slow]
N_STEPS = 100


def elliptic(m):
    m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC


@pytest.fixture(scope="module")
def ant_elliptic():
    env = Ant("safe")
    env.sim = MjxTask(env.sim.xml_path, env.frame_skip, "xml", edit=elliptic)
    params = env.default_params()
    return env, params, jax.jit(env.step)


def start_state(env, seed):
    rng = np.random.default_rng(seed)
    qpos = np.asarray(env.init_qpos) + rng.uniform(-0.1, 0.1, env.nq)
    qvel = 0.1 * rng.normal(size=env.nv)
    data = env.sim.init_data(qpos.astype(np.float32), qvel.astype(np.float32))
    obs = env._obs(data, jnp.zeros((env.nbody, 6)))
    return make_state(obs, data, info=env._info(0.0, False, False, False))


def test_physics_matches_mj_step_elliptic(ant_elliptic, resync_parity):
    env, params, step = ant_elliptic
    state = start_state(env, 0)
    dq, dv, _ = resync_parity(step, state, params, env.sim.mj_model, env.frame_skip, N_STEPS)
    print(f"ant (elliptic): max |dqpos| {dq.max():.2e}, max |dqvel| {dv.max():.2e}")
    # float32 vs float64 through RK4 and contact onsets: see module docstring
    assert dq.max() < 1e-3 and dv.max() < 2e-2


def test_reward_obs_and_safety_cost_match_gymnasium(ant_elliptic):
    """gymnasium Ant-v5 (elliptic cone) from our exact state, including the torso xpos that
    gymnasium reads before stepping; r, b, obs and termination must agree."""
    env, params, step = ant_elliptic
    g = gym.make("Ant-v5").unwrapped
    g.reset(seed=0)
    g.model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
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


def test_unhealthy_torso_height_terminates(ant_elliptic):
    env, params, step = ant_elliptic
    state = start_state(env, 3)
    low = state.sim.replace(qpos=state.sim.qpos.at[2].set(0.05), qvel=state.sim.qvel * 0)
    nxt = step(jax.random.key(0), state._replace(sim=low), jnp.zeros(8), params)
    assert bool(nxt.terminated) and float(nxt.info["nan_state"]) == 0.0
    ok = step(jax.random.key(0), state, jnp.zeros(8), params)
    assert not bool(ok.terminated)


def test_xml_pyramidal_cone_contact_free_steps_match(resync_parity):
    env = Ant("safe")
    params = env.default_params()
    state = start_state(env, 0)
    dq, dv, _ = resync_parity(jax.jit(env.step), state, params, env.sim.mj_model, 5, N_STEPS)
    print(
        f"ant (XML pyramidal): max |dqvel| {dv.max():.2e}, median {np.median(dv):.2e}, "
        f"steps with |dqvel| < 2e-3: {np.mean(dv < 2e-3):.0%}"
    )
    assert np.median(dv) < 2e-3  # contact-free steps agree; contact onsets: module docstring
    assert dq.max() < 2e-2
