"""Shared helpers of the MJX tests: re-synced stepping against CPU MuJoCo."""

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def _resync_parity(step, state, params, mj_model, frame_skip, n_steps, seed=0, data_of=None):
    """Step our env and ``mujoco.mj_step`` from the same state for ``n_steps`` env steps.

    Before every env step the CPU MuJoCo data is set to our (float32) qpos, qvel and
    solver warm start; both then apply the same control for ``frame_skip`` substeps.

    Returns:
        ``(max |dqpos|, max |dqvel|)`` per step as two ``[n_steps]`` arrays, and the final state.
    """
    import jax
    import mujoco

    data_of = data_of or (lambda s: s.sim)
    d = mujoco.MjData(mj_model)
    rng = np.random.default_rng(seed)
    dq, dv = [], []
    for i in range(n_steps):
        a = rng.uniform(-1.0, 1.0, mj_model.nu).astype(np.float32)
        ours = data_of(state)
        d.qpos[:] = np.asarray(ours.qpos)
        d.qvel[:] = np.asarray(ours.qvel)
        d.qacc_warmstart[:] = np.asarray(ours.qacc_warmstart)
        d.ctrl[:] = a
        mujoco.mj_step(mj_model, d, nstep=frame_skip)
        state = step(jax.random.key(i), state, a, params)
        ours = data_of(state)
        dq.append(np.abs(np.asarray(ours.qpos) - d.qpos).max())
        dv.append(np.abs(np.asarray(ours.qvel) - d.qvel).max())
    return np.array(dq), np.array(dv), state


@pytest.fixture(scope="session")
def resync_parity():
    return _resync_parity
