"""FetchReach on MJX: the missing-package error, and the end effector vs CPU MuJoCo.

The reference is CPU MuJoCo (float64) stepping gymnasium-robotics' *unmodified* reach.xml
(margins as in the file) with the Fetch control law and set-up written here from the
gymnasium-robotics source (``_env_setup`` / ``_set_action`` / ``mocap_set_action`` /
``_step_callback``): each step the mocap is placed at the gripper link's pose + (0.05 a[:3],
quaternion + (1, 0, 1, 0)), 20 substeps run, the fingers are reset to 0 and ``mj_forward``
is called. (gymnasium-robotics' own env cannot run on mujoco >= 3.17, platform notes.)

Why the first version of this test failed (diagnosed with one jitted ``mjx.step`` in float64
against ``mj_step`` from the same state, contacts off): MuJoCo 4.0.1 and MJX 3.17 build the
same weld-constraint rows (``efc_pos``, ``efc_J``, ``efc_D`` and stiffness/damping equal)
but a different reference acceleration ``efc_aref`` on the weld rows (by up to 0.18 of ~100
m/s^2; the joint-limit rows agree exactly). So each 20-substep env step moves the gripper by
a slightly different amount (median 0.4 mm of a median 27 mm step), and because every step
re-anchors the mocap at the *current* gripper pose, nothing pulls two free runs back
together: they drift apart by ~1.4 cm over the episode (measured), while that test asked for
2 mm. The checks are therefore: every step re-synced to our state (like the other parity
tests), and the free run; both bounds are the measured values with margin.

Compile cost: the env's model keeps robot-floor and robot-table contacts (16 convex mesh
geoms); its reset and step took 5.6 minutes of CPU (15 minutes wall on the shared 2-core
machine; one compile alone 6.9 minutes wall), so that variant is marked ``heavy``. It passed
there with the same numbers as the contact-free one (the same model with contacts disabled,
also ``heavy`` now). The default run steps ``fetch-reach-fingers`` (the same model with only
the two finger boxes' contacts) along the trajectory: its reset and step are the programs
the table-contact test compiles anyway. On this trajectory CPU MuJoCo on the env's
(zero-margin) model and on the model under test has no contact in any substep (asserted), so
the three variants differ in the compiled program, not in the physics compared.
"""

import collections
import copy
import importlib.util

import jax
import mujoco
import numpy as np
import pytest

import envs_jax.mjx.base as mjx_base
from envs_jax.mjx import fetch_reach
from envs_jax.mjx.base import MjxTask

ACTIONS = np.concatenate(  # random moves, then a long push that reaches the arm's range
    [np.random.default_rng(0).uniform(-1, 1, (30, 4)), np.tile([1.0, -1.0, 0.5, 0.0], (20, 1))]
).astype(np.float32)
#: Measured on CPU (jax 0.10.2, mujoco 4.0.1, mjx 3.17, contact-free variant): one re-synced
#: step differs by at most 1.8 mm (median 0.4 mm, median step length 27 mm); the free run
#: drifts by 14.1 mm over 0.46 m of travel; ``fetch-reach-fingers`` gives the same numbers
#: (1.80e-3, 4.0e-4, 2.67e-2, 1.41e-2 m). Bounds: measured x ~1.7 (module docstring).
ONE_STEP_M = 3e-3
FREE_DRIFT_M = 2.5e-2


def test_missing_gymnasium_robotics_names_the_package(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        mjx_base.importlib.util,
        "find_spec",
        lambda name, *a: None if name == "gymnasium_robotics" else real(name, *a),
    )
    with pytest.raises(mjx_base.MissingPackageError, match="pip install gymnasium-robotics"):
        fetch_reach.FetchReach()


#: gymnasium-robotics FetchReach set-up (``fetch/reach.py``, ``fetch_env.py`` ``_env_setup``),
#: written out here so that the reference does not reuse the env's own set-up code.
REF_INITIAL_QPOS = {"robot0:slide0": 0.4049, "robot0:slide1": 0.48, "robot0:slide2": 0.0}
REF_GRIPPER_TARGET = np.array([-0.498, 0.005, -0.431 + 0.2])  # gripper_extra_height = 0.2
REF_QUAT = np.array([1.0, 0.0, 1.0, 0.0])


class CpuFetch:
    """CPU MuJoCo running the Fetch control law (module docstring) on a given model."""

    def __init__(self, m):
        name2id = lambda kind, name: mujoco.mj_name2id(m, kind, name)  # noqa: E731
        for i in range(m.neq):  # gymnasium-robotics reset_mocap_welds
            if m.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
                m.eq_data[i, :7] = [0, 0, 0, 0, 0, 0, 1]
        self.m, self.d = m, mujoco.MjData(m)
        self.site = name2id(mujoco.mjtObj.mjOBJ_SITE, "robot0:grip")
        self.link = name2id(mujoco.mjtObj.mjOBJ_BODY, "robot0:gripper_link")
        self.fingers = [
            m.jnt_qposadr[name2id(mujoco.mjtObj.mjOBJ_JOINT, j)]
            for j in ("robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint")
        ]
        d = self.d
        for name, value in REF_INITIAL_QPOS.items():
            d.qpos[m.jnt_qposadr[name2id(mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
        mujoco.mj_forward(m, d)
        d.mocap_pos[0] = REF_GRIPPER_TARGET + d.site_xpos[self.site]
        d.mocap_quat[0] = REF_QUAT
        for _ in range(10):
            mujoco.mj_step(m, d, nstep=20)

    @property
    def grip(self):
        return self.d.site_xpos[self.site].copy()

    def sync(self, data):
        """Put the reference at our state (qpos, qvel, warm start, mocap pose), mj_forward."""
        d = self.d
        d.qpos[:], d.qvel[:] = np.asarray(data.qpos), np.asarray(data.qvel)
        d.qacc_warmstart[:] = np.asarray(data.qacc_warmstart)
        d.mocap_pos[:], d.mocap_quat[:] = np.asarray(data.mocap_pos), np.asarray(data.mocap_quat)
        mujoco.mj_forward(self.m, d)

    def step(self, a, on_substep=None):
        """One env step (20 substeps); returns the most contacts seen in a substep.

        ``on_substep(d)`` (optional) sees the ``MjData`` after every substep."""
        d, a = self.d, np.clip(a, -1.0, 1.0)
        d.mocap_pos[0] = d.xpos[self.link] + 0.05 * a[:3]
        d.mocap_quat[0] = d.xquat[self.link] + REF_QUAT
        ncon = 0
        for _ in range(20):
            mujoco.mj_step(self.m, d)
            ncon = max(ncon, d.ncon)
            if on_substep is not None:
                on_substep(d)
        d.qpos[self.fingers] = 0.0
        mujoco.mj_forward(self.m, d)
        return ncon


def xml_model():
    return mujoco.MjModel.from_xml_path(fetch_reach.reach_xml())


def contact_free(m):
    fetch_reach.edit_model(m)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT


#: The tests sharing an env fixture run on one xdist worker (``--dist loadgroup``).
robot_group = pytest.mark.xdist_group("fetch_robot_env")
fingers_group = pytest.mark.xdist_group("fetch_fingers_env")


@pytest.fixture(scope="module")
def robot_env():
    """The default env, built once per module (its 15 mesh hulls take seconds to load)."""
    return fetch_reach.FetchReach()


@pytest.fixture(scope="module")
def fingers_env():
    """``fetch-reach-fingers``, built once per module."""
    return fetch_reach.FetchReach(contacts="fingers")


@pytest.fixture(scope="module")
def fingers(fingers_env):
    """``fetch-reach-fingers``' ``(env, params, reset, step)``: one compile for the module."""
    env = fingers_env
    return env, env.default_params(), jax.jit(env.reset), jax.jit(env.step)


@pytest.fixture(
    scope="module",
    params=[
        pytest.param("fingers", marks=fingers_group),
        pytest.param("contact-free", marks=[pytest.mark.heavy, robot_group]),
        pytest.param("env-model", marks=[pytest.mark.heavy, robot_group]),
    ],
)
def fetch(request):
    """``(env, params, reset, step)``: ``fetch-reach-fingers``' compiled programs (shared with
    the table test), or the env's model or its contact-free copy (module docstring)."""
    if request.param == "fingers":
        return request.getfixturevalue("fingers")
    env = request.getfixturevalue("robot_env")
    if request.param == "contact-free":  # a copy: robot_env keeps the env's own model
        env = copy.copy(env)
        env.sim = MjxTask(fetch_reach.reach_xml(), fetch_reach.N_SUBSTEPS, "xml", contact_free)
    return env, env.default_params(), jax.jit(env.reset), jax.jit(env.step)


@pytest.mark.slow
@pytest.mark.parity
@robot_group
def test_contact_free_variant_sees_no_contact_in_the_env_model(robot_env):
    """The env's own (zero-margin) model on CPU: no contact on the test trajectory. The
    ``fingers`` model's contact pairs are a subset of this model's, so it has none either."""
    ref = CpuFetch(robot_env.sim.mj_model)
    assert max(ref.step(a) for a in ACTIONS) == 0


@pytest.mark.slow
@pytest.mark.parity
def test_end_effector_follows_cpu_mujoco(fetch):
    env, params, reset, step = fetch
    # no contact on the trajectory in the model under test either (CPU MuJoCo, on a copy)
    assert max(CpuFetch(copy.deepcopy(env.sim.mj_model)).step(a) for a in ACTIONS) == 0
    state = reset(jax.random.key(0), params)
    free, synced = CpuFetch(xml_model()), CpuFetch(xml_model())
    np.testing.assert_allclose(np.asarray(state.obs[:3]), free.grip, atol=1e-3)
    one_step, moved, drift, travel = [], [], [], []
    start = free.grip
    for i, a in enumerate(ACTIONS):
        synced.sync(state.sim.data)
        before = synced.grip
        synced.step(a)
        free.step(a)
        state = step(jax.random.key(i), state, a, params)
        grip = np.asarray(state.obs[:3])
        one_step.append(np.abs(grip - synced.grip).max())
        moved.append(np.abs(synced.grip - before).max())
        drift.append(np.abs(grip - free.grip).max())
        travel.append(np.abs(free.grip - start).max())
        np.testing.assert_allclose(
            float(state.cost), np.linalg.norm(grip - np.asarray(state.obs[13:])), rtol=1e-5
        )
    one_step, drift = np.array(one_step), np.array(drift)
    print(
        f"fetch grip: one-step error max {one_step.max():.2e} m (median {np.median(one_step):.2e}"
        f", step length median {np.median(moved):.2e}); free drift {drift.max():.2e} m, travel "
        f"{max(travel):.2f} m"
    )
    assert max(travel) > 0.1  # the test moved the arm
    assert one_step.max() < ONE_STEP_M
    assert drift.max() < FREE_DRIFT_M
    # observation layout (notes §2.7): achieved goal = grip, fingers blocked at 0
    np.testing.assert_array_equal(np.asarray(state.obs[10:13]), np.asarray(state.obs[:3]))
    np.testing.assert_allclose(np.asarray(state.obs[3:5]), 0.0, atol=1e-6)
    assert not bool(state.terminated)


@pytest.mark.slow
@pytest.mark.parity
@fingers_group
def test_fingers_variant_keeps_every_contact_that_cpu_mujoco_makes(fingers_env):
    """``fetch-reach-fingers`` keeps only the two finger boxes' contacts (with the table and
    the floor). CPU MuJoCo on the UNMODIFIED reach.xml, 20 episodes of random actions and 20
    of a greedy reach towards goals drawn as gymnasium-robotics draws them (initial grip +
    U(-0.15, 0.15)^3, down to 1.5 cm below the table top): every penetrating contact involves
    a finger, except robot self-contacts, which the default env drops too; finger-table
    contacts do occur, so the check is not empty."""
    m = xml_model()
    body = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or ""
    kinds = collections.Counter()

    def record(d):
        for c in d.contact[: d.ncon]:
            if c.dist < 0:
                b1, b2 = body(c.geom1), body(c.geom2)
                if {b1, b2} & set(fetch_reach.FINGER_BODIES):
                    kinds["finger"] += 1
                elif b1.startswith("robot0:") and b2.startswith("robot0:"):
                    kinds["robot-self"] += 1
                else:
                    kinds[f"{b1}/{b2}"] += 1

    rng = np.random.default_rng(1)
    for policy in ("random", "greedy"):
        for _ in range(20):
            ref = CpuFetch(m)
            goal = ref.grip + rng.uniform(-0.15, 0.15, 3)
            for _ in range(50):
                if policy == "random":
                    a = rng.uniform(-1.0, 1.0, 4)
                else:
                    a = np.append(np.clip((goal - ref.grip) / 0.05, -1.0, 1.0), 0.0)
                ref.step(a, record)
    print("penetrating contacts (substeps x contacts):", dict(kinds))
    assert kinds["finger"] > 0
    assert set(kinds) <= {"finger", "robot-self"}, dict(kinds)
    # and the variant's model collides exactly the finger geoms of the robot
    fm = fingers_env.sim.mj_model
    colliding = {
        mujoco.mj_id2name(fm, mujoco.mjtObj.mjOBJ_BODY, int(fm.geom_bodyid[g]))
        for g in range(fm.ngeom)
        if fm.geom_contype[g] | fm.geom_conaffinity[g]
    }
    assert {b for b in colliding if b and b.startswith("robot0:")} == set(fetch_reach.FINGER_BODIES)


#: Down onto the table, then along it (the fingers press on the table top throughout).
TABLE_ACTIONS = np.concatenate(
    [np.tile([0.0, 0.0, -1.0, 0.0], (8, 1)), np.tile([0.6, 0.4, -0.5, 0.0], (12, 1))]
).astype(np.float32)


@pytest.mark.slow
@pytest.mark.parity
@fingers_group
def test_fingers_variant_follows_cpu_mujoco_in_contact_with_the_table(fingers):
    """``fetch-reach-fingers`` pressed onto the table: the grip follows CPU MuJoCo on the
    unmodified XML step by step (re-synced) and in a free run, with finger-table contacts
    present in the reference."""
    env, params, reset, step = fingers
    state = reset(jax.random.key(0), params)
    free, synced = CpuFetch(xml_model()), CpuFetch(xml_model())
    one_step, drift, contacts = [], [], 0
    for i, a in enumerate(TABLE_ACTIONS):
        synced.sync(state.sim.data)
        synced.step(a)
        contacts = max(contacts, free.step(a))
        state = step(jax.random.key(i), state, a, params)
        grip = np.asarray(state.obs[:3])
        one_step.append(np.abs(grip - synced.grip).max())
        drift.append(np.abs(grip - free.grip).max())
    print(
        f"fingers on table: one-step error max {max(one_step):.2e} m, free drift "
        f"{max(drift):.2e} m, grip z {free.grip[2]:.3f}, most contacts {contacts}"
    )
    assert contacts > 0 and free.grip[2] < 0.45  # the fingers were on the table
    assert max(one_step) < ONE_STEP_M
    assert max(drift) < FREE_DRIFT_M


@pytest.mark.heavy
@fingers_group
def test_refresh_kinematics_gives_what_mj_forward_gives_the_task(fingers_env):
    """After the finger reset the step recomputes only positions and velocities instead of a
    whole ``mjx.forward``; the fields the task reads are those of ``mjx.forward``.

    Heavy (a whole ``mjx.forward`` of the fingers model compiled on its own: ~3 minutes of
    the 2-core CI machine); the fingers-variant tests above step through the same
    ``refresh_kinematics`` against CPU MuJoCo in every CI run."""
    from mujoco import mjx

    env = fingers_env
    sim = env.sim
    data = env.reset(jax.random.key(0), env.default_params()).sim.data
    rng = np.random.default_rng(0)
    data = data.replace(  # a moving arm away from the stored start state
        qpos=data.qpos + 0.05 * rng.standard_normal(data.qpos.shape).astype(np.float32),
        qvel=0.5 * rng.standard_normal(data.qvel.shape).astype(np.float32),
    )
    full, fast = jax.jit(
        lambda d: (mjx.forward(sim.model, d), fetch_reach.refresh_kinematics(sim.model, d))
    )(data)
    for field in ("xpos", "xquat", "site_xpos", "subtree_com", "cvel"):
        np.testing.assert_allclose(
            np.asarray(getattr(fast, field)), np.asarray(getattr(full, field)), atol=1e-6
        )
    goal = np.zeros(3, np.float32)
    np.testing.assert_allclose(
        np.asarray(env._obs(fast, goal)), np.asarray(env._obs(full, goal)), atol=1e-6
    )
