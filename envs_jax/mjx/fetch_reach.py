"""FetchReach on MJX (thesis §5-1-6, eq. 5-11; notes §2.7).

Model: gymnasium-robotics' own ``envs/assets/fetch/reach.xml`` (with its meshes), loaded
from the installed ``gymnasium-robotics`` package at run time (a clear
``MissingPackageError`` names the package when it is absent). Timestep 0.002 s,
``n_substeps`` 20, so dt = 0.04 s (25 Hz), as gymnasium-robotics' ``FetchReach-v4``.

Model changes (the smallest that lets ``mjx.put_model`` load it; platform notes):

* ``geom_margin`` and ``geom_gap`` set to 0 (the XML has margin 1e-3 on some geoms; MJX
  3.17 raises "(PLANE, MESH) margin/gap not implemented"). Nothing should touch anything
  in a reach task, so this only shifts by 1 mm where contacts of the robot base with the
  floor activate. ``tests/envs/mjx/test_mjx_fetch.py`` checks that the end effector
  follows the same path as CPU MuJoCo stepping the *unmodified* XML.
* Robot self-collisions are switched off (robot geoms keep ``contype`` 1 and get
  ``conaffinity`` 0, so they still collide with the floor and the table, which have
  both bits): CPU MuJoCo on the unmodified XML never produced a robot-robot contact in
  250 random-action steps (only floor-base and finger-table contacts), while the ~100
  convex mesh-mesh pairs make the MJX program enormous to compile.
* The weld's relative pose is reset to identity before compiling, as gymnasium-robotics'
  ``reset_mocap_welds`` does at set-up.

``fetch-reach-fingers`` (``contacts="fingers"``) goes one step further: only the two finger
boxes keep their contacts (with the table and the floor); every other robot geom gets
``contype`` 0. MJX groups collisions per geom-type pair and per distinct mesh, so the
default model compiles 32 collision functions (15 meshes x {floor, table} + the fingers)
and this variant 2. CPU MuJoCo on the *unmodified* XML, under random actions and a greedy
reach towards goals drawn as here (down to 1.5 cm below the table top), made penetrating
contacts only between the fingers and the table, plus rare robot self-contacts, which the
default drops too (``test_fingers_variant_keeps_every_contact_that_cpu_mujoco_makes``).
Pressed onto the table, its grip follows CPU MuJoCo within 1.3 mm per re-synced step and
7 mm in a 20-step free run (``test_fingers_variant_follows_cpu_mujoco_in_contact_with_the_table``).
On one H100 (December 2026, ``benchmarks/RESULTS.md``) it runs 4096 envs at 1.05x the raw
``mjx.step`` rate of its model (step program: 67 s of XLA compile). GPU memory: in the
default, the separating-axis test of the robot base's mesh (2132 hull vertices) against
the table box (MJX ``_sat_gaussmap``) holds one ``[batch x 1832 axes, 2132]`` float32
product (59.6 GiB at 4096 envs, about 15 MiB per env), which does not fit an H100 beside
the rest of a 4096-env program; use ``fetch-reach-fingers`` or fewer envs there.

Parity (``tests/envs/mjx/test_mjx_fetch.py``): MJX 3.17 and MuJoCo 4.0.1 compute the weld
constraint's reference acceleration slightly differently (everything else in the constraint
rows agrees in float64), so from the same state one env step moves the grip by up to ~2 mm
differently (median 0.4 mm of a 27 mm step), and free runs drift apart by ~1.4 cm per
50-step episode: the mocap is re-anchored at the current grip every step, so nothing pulls
them back. That is a MuJoCo-version difference, not a modelling one.

Control law (gymnasium-robotics ``MujocoFetchEnv._set_action`` / ``mocap_set_action``):
the action ``a`` in ``[-1, 1]^4`` (plus ``params.disturbance`` and Gaussian
``params.action_noise``, then clipped to ``[-1, 1]`` as gymnasium-robotics clips
actions) moves the mocap body to ``gripper_link.xpos + 0.05 a[:3]`` with quaternion
``gripper_link.xquat + (1, 0, 1, 0)`` (normalised by MuJoCo); ``a[3]`` (gripper) is
ignored because the gripper is blocked: after the substeps both finger joints are set to 0
and ``mj_forward`` is called (``_step_callback``); we recompute only the positions and
velocities that forward pass feeds into the task (``refresh_kinematics``).

Initial state: gymnasium-robotics' ``_env_setup`` run once on the host with CPU MuJoCo
(slides at 0.4049, 0.48, 0; mocap 0.2 m above the start; 10 x 20 substeps). Reset
restores that state (including the mocap pose; gymnasium-robotics leaves the mocap where
it was, which has no effect because every step re-seats it on the gripper) and samples
the goal ``g = initial_grip + U(-0.15, 0.15)^3`` (``target_range``).

Observation (16-D) = ``observation (10) ++ achieved_goal (3) ++ desired_goal (3)`` (notes
§2.7): grip position, finger positions (2), grip linear velocity * dt, finger velocities
* dt, grip position, goal.

Signals (50 steps; MDP): cost ``c = ||grip - g||`` (eq. 5-11 with the corrected sign,
notes §2.7: the original code used the raw negative dense reward), reward ``-c``, safety
cost 0, violation 0; ``info["is_success"]`` = distance < 0.05. Never terminates except on
a NaN action (the thesis code forces done = False).

Physics failure (``envs_jax.mjx.base``): a step whose velocities leave the model's bound
(timestep 0.002 s: 1571 rad/s per hinge, extent / h = 1387 m/s per slide) in any substep,
or become non-finite, is discarded (the previous state kept), ends the episode as
truncated, and sets ``info["diverged"]`` (``info["nan_state"]`` too if non-finite).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.base import Box, EnvState, check_action, f32, make_state, sanitize_action
from envs_jax.mjx.base import (
    MjxTask,
    guard_physics,
    guard_signals,
    package_asset,
    site_linvel,
)

#: gymnasium-robotics FetchReach constants (reach.py / fetch_env.py).
INITIAL_QPOS = {"robot0:slide0": 0.4049, "robot0:slide1": 0.48, "robot0:slide2": 0.0}
GRIPPER_OFFSET = (-0.498, 0.005, -0.431)
GRIPPER_EXTRA_HEIGHT = 0.2
GRIPPER_QUAT_DELTA = (1.0, 0.0, 1.0, 0.0)
POS_SCALE = 0.05
N_SUBSTEPS = 20
FINGERS = ("robot0:r_gripper_finger_joint", "robot0:l_gripper_finger_joint")


def reach_xml() -> str:
    """Path of gymnasium-robotics' ``reach.xml`` (raises MissingPackageError if absent)."""
    return package_asset(
        "gymnasium_robotics", "gymnasium-robotics", "envs", "assets", "fetch", "reach.xml"
    )


#: Bodies whose geoms keep their contacts in the ``fingers`` variant.
FINGER_BODIES = ("robot0:r_gripper_finger_link", "robot0:l_gripper_finger_link")
CONTACTS = ("robot", "fingers")


def edit_model(m: Any, contacts: str = "robot") -> None:
    """The model changes listed in the module docstring (in place).

    ``contacts="fingers"`` also switches off every robot geom's contacts except the two
    finger boxes' (with the table and the floor), see the module docstring.
    """
    import mujoco

    if contacts not in CONTACTS:
        raise ValueError(f"contacts must be one of {CONTACTS}, got {contacts!r}")
    m.geom_margin[:] = 0.0
    m.geom_gap[:] = 0.0
    for g in range(m.ngeom):
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or ""
        if body.startswith("robot0:") and m.geom_contype[g]:
            m.geom_conaffinity[g] = 0
            if contacts == "fingers" and body not in FINGER_BODIES:
                m.geom_contype[g] = 0
    reset_mocap_welds(m)


def reset_mocap_welds(m: Any) -> None:
    """gymnasium-robotics ``reset_mocap_welds``: identity relative pose of every weld."""
    import mujoco

    for i in range(m.neq):
        if m.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
            m.eq_data[i, :7] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]


def env_setup(m: Any) -> Any:
    """gymnasium-robotics ``_env_setup`` on CPU MuJoCo; returns the settled ``MjData``."""
    import mujoco

    d = mujoco.MjData(m)
    for name, value in INITIAL_QPOS.items():
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    mujoco.mj_forward(m, d)
    grip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "robot0:grip")
    offset = np.asarray(GRIPPER_OFFSET) + np.array([0.0, 0.0, GRIPPER_EXTRA_HEIGHT])
    d.mocap_pos[0] = offset + d.site_xpos[grip]
    d.mocap_quat[0] = GRIPPER_QUAT_DELTA
    for _ in range(10):
        mujoco.mj_step(m, d, nstep=N_SUBSTEPS)
    return d


def refresh_kinematics(model: Any, data: Any) -> Any:
    """What gymnasium-robotics' ``mj_forward`` after the finger reset feeds into the task:
    positions (``kinematics``, ``com_pos``) and body velocities (``com_vel``) at the new qpos.

    The rest of ``mj_forward`` (collision, constraint solve, accelerations) is left out: the
    observation, reward and cost read only positions and velocities, and the next
    ``mj_step`` recomputes all of it from (qpos, qvel, ctrl, mocap, ``qacc_warmstart``) --
    ``mj_forward`` does not write ``qacc_warmstart``, only ``mj_step``'s advance does -- so the
    trajectory is the same. It keeps one constraint solve (and, with contacts, one collision
    pass) out of the step program: ``contacts``/``qacc``/``efc_*`` in the returned data are
    those of the last substep, before the finger reset.
    """
    from mujoco import mjx

    data = mjx.kinematics(model, data)
    return mjx.com_vel(model, mjx.com_pos(model, data))


class FetchSim(NamedTuple):
    """Simulator state: the ``mjx.Data`` and the ``[3]`` goal position."""

    data: Any
    goal: jax.Array


class FetchReachParams(NamedTuple):
    """Parameters (float32 arrays).

    Attributes:
        disturbance: ``[4]`` added to the action before clipping (notes §3).
        action_noise: ``[]`` std of Gaussian noise added to the action.
        target_range: ``[]`` half-width of the goal box, 0.15 m (gymnasium-robotics).
        distance_threshold: ``[]`` success radius 0.05 m (gymnasium-robotics; logging only).
    """

    disturbance: jax.Array
    action_noise: jax.Array
    target_range: jax.Array
    distance_threshold: jax.Array


class FetchReach:
    """MJX FetchReach with cost = distance to the goal (eq. 5-11).

    Args:
        solver: ``"xml"`` (the XML's solver = CPU MuJoCo) or ``"fast"``.
        contacts: ``"robot"`` (robot geoms against floor and table) or ``"fingers"`` (only
            the two finger boxes; ``fetch-reach-fingers``, see the module docstring).
    """

    costly_reset = True  # reset = a physics forward pass (lyajax.rollout.reset_per_step)

    max_steps = 50
    action_size = 4
    obs_size = 16

    def __init__(self, solver: str = "xml", contacts: str = "robot"):
        self.name = "fetch-reach" + ("" if solver == "xml" else f"-{solver}")
        self.name += "" if contacts == "robot" else f"-{contacts}"
        edit = lambda m: edit_model(m, contacts)
        self.sim = MjxTask(reach_xml(), N_SUBSTEPS, solver, edit=edit)
        d0 = env_setup(self.sim.mj_model)
        self.init_qpos = np.asarray(d0.qpos, np.float32)
        self.init_qvel = np.asarray(d0.qvel, np.float32)
        self.init_mocap_pos = np.asarray(d0.mocap_pos, np.float32)
        self.init_mocap_quat = np.asarray(d0.mocap_quat, np.float32)
        self.grip = self.sim.site_id("robot0:grip")
        self.initial_grip = np.asarray(d0.site_xpos[self.grip], np.float32)
        self.gripper_link = self.sim.body_id("robot0:gripper_link")
        self.finger_q = np.array([self.sim.joint_qposadr(j) for j in FINGERS])
        self.finger_v = np.array([self.sim.joint_dofadr(j) for j in FINGERS])
        self.observation_space = Box(-jnp.inf, jnp.inf, (self.obs_size,))
        self.action_space = Box(-1.0, 1.0, (self.action_size,))

    def default_params(self) -> FetchReachParams:
        return FetchReachParams(
            disturbance=jnp.zeros(self.action_size, jnp.float32),
            action_noise=f32(0.0),
            target_range=f32(0.15),
            distance_threshold=f32(0.05),
        )

    def _obs(self, data, goal) -> jax.Array:
        dt = f32(self.sim.dt)
        grip = data.site_xpos[self.grip]
        vel = site_linvel(self.sim, data, self.grip) * dt
        fingers = data.qpos[self.finger_q]
        finger_vel = data.qvel[self.finger_v] * dt
        return jnp.concatenate([grip, fingers, vel, finger_vel, grip, goal])

    def _signals(self, data, goal, params, nan_action, nan_state, diverged):
        dist = jnp.linalg.norm(data.site_xpos[self.grip] - goal)
        info = {
            "distance": dist,
            "is_success": dist < params.distance_threshold,
            "violation": 0.0,
            "nan_action": nan_action,
            "nan_state": nan_state,
            "diverged": diverged,
        }
        return dist, info

    def reset(self, key: jax.Array, params: FetchReachParams) -> EnvState:
        r = params.target_range
        goal = f32(self.initial_grip) + jax.random.uniform(key, (3,), jnp.float32, -r, r)
        data = self.sim.init_data(
            self.init_qpos,
            self.init_qvel,
            mocap_pos=jnp.asarray(self.init_mocap_pos),
            mocap_quat=jnp.asarray(self.init_mocap_quat),
        )
        dist, info = self._signals(data, goal, params, False, False, False)
        return make_state(
            self._obs(data, goal), FetchSim(data, goal), reward=-dist, cost=dist, info=info
        )

    def apply_action(self, data, a: jax.Array):
        """Mocap control law + substeps + blocked gripper (module docstring).

        Returns:
            ``(data, exceeded)``, ``exceeded`` from ``MjxTask.checked_physics``.
        """
        pos = data.xpos[self.gripper_link] + POS_SCALE * a[:3]
        quat = data.xquat[self.gripper_link] + f32(GRIPPER_QUAT_DELTA)
        data = data.replace(mocap_pos=pos[None], mocap_quat=quat[None])
        data, exceeded = self.sim.checked_physics(data, jnp.zeros(0, jnp.float32))
        data = data.replace(qpos=data.qpos.at[self.finger_q].set(0.0))
        return refresh_kinematics(self.sim.model, data), exceeded

    def step(self, key, state: EnvState, action, params: FetchReachParams) -> EnvState:
        action = check_action(action, self.action_size, self.name)
        action, nan_action = sanitize_action(action)
        noise = params.action_noise * jax.random.normal(key, (self.action_size,), jnp.float32)
        a = jnp.clip(action + params.disturbance + noise, -1.0, 1.0)
        prev = state.sim.data
        data, nan_state, diverged = guard_physics(prev, *self.apply_action(prev, a))
        goal = state.sim.goal
        dist, info = self._signals(data, goal, params, nan_action, nan_state, diverged)
        reward, dist, _, diverged = guard_signals(-dist, dist, 0.0, diverged)
        info["diverged"] = diverged
        return make_state(
            self._obs(data, goal),
            FetchSim(data, goal),
            reward=reward,
            cost=dist,
            terminated=nan_action,
            truncated=diverged & ~nan_action,
            t=state.t + 1,
            info=info,
        )

    def disturbance_direction(self, state: EnvState, action: jax.Array) -> jax.Array:
        """-sign(a): the LAC paper's action impulse direction (notes §3)."""
        return -jnp.sign(jnp.asarray(action, jnp.float32))
