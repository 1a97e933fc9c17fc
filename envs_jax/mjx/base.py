"""Shared machinery of the MJX tasks: model loading, solver variants, stepping, divergence guard.

Models are read at run time from the asset files of the *installed* gymnasium /
gymnasium-robotics packages (never copied into this repository), compiled with CPU
MuJoCo, optionally edited (solver options; Fetch's contact margins), and moved to the
accelerator with ``mjx.put_model``. One env step is ``frame_skip`` calls of
``mjx.step`` inside a ``lax.scan`` with the control held fixed, exactly like
gymnasium's ``MujocoEnv.do_simulation`` (``mj_step(..., nstep=frame_skip)``).

Solver variants:

* ``"xml"`` (default): the XML's own options, i.e. what CPU MuJoCo (and so
  gymnasium) uses. For gymnasium's ``half_cheetah.xml`` and ``ant.xml`` that is
  Newton, 100 iterations, 50 line-search steps, tolerance 1e-8.
* ``"fast"``: Newton, 2 iterations, 4 line-search steps. Its drift from CPU MuJoCo is
  measured by ``tests/envs/mjx/test_mjx_halfcheetah.py`` (``test_fast_solver_drift``).
  Until 2026-12-17 it was brax's MJX ant setting, 1 iteration, which is not safe to train
  HalfCheetah on. ``benchmarks/mjx_stability.py`` (4096 envs, 1e7 uniform-random-action env
  steps, one NVIDIA H100, MJX 3.17.0, float32, 2026-12-17; files
  ``benchmarks/results/mjx-stability_nvidia_h100_80gb_hbm3_2026-12-17_*.json``) counted,
  for ``halfcheetah-safe-fast``:

  ========== ======================= =================== =================== ============
  iterations diverged per 1e7        accepted, |b| > 1e3 peak |qvel| / bound env steps/s
  ========== ======================= =================== =================== ============
  1          135                     2.6 k per 1e7       0.99                1.02 M
  2          0 (95 % upper: 3.0)     0                   0.19                617 k
  4          0 (95 % upper: 3.0)     0                   0.10                429 k
  ========== ======================= =================== =================== ============

  Two iterations remove both the blow-ups and the wrong-but-finite physics (at 1 iteration
  the cheetah's root reaches tens of m/s, and safety costs up to 5.6e3 pass the guard) at
  0.60x the 1-iteration rate; 4 iterations run at 0.69x the 2-iteration rate and buy
  nothing measurable.
  ``ant-safe-fast`` is clean at both 1 and 2 iterations (0 in 4.9 M and 6.1 M steps; 242 k and
  150 k env steps/s). One variant serves both tasks, and it takes the safer setting. CPU MuJoCo
  agrees (December 2026): 3 blow-ups in 1e5 steps at 1 iteration, none in 1e6 at 2. The XML
  solver (``halfcheetah-safe``) ran 1.2 M steps without one at 70.5 k env steps/s. What these
  counts cannot show is the rate the goal of 1 per 1e8 steps asks about: that needs 3e8
  steps per name without an event.

Physics failure policy (what a learner may see). After every substep the guard checks
the velocities against a bound derived from the model (:func:`velocity_bound`):

    |qvel_i| <= pi / h          for a rotational DOF (hinge, ball, free-joint rotation)
    |qvel_i| <= extent / h      for a translational DOF (slide, free-joint translation)

with ``h = opt.timestep`` and ``extent = mj_model.stat.extent`` (MuJoCo's size of the
whole model). A rotational DOF beyond pi / h turns more than half a revolution per
substep, which no integrator resolves (the angle aliases); a translational DOF beyond
extent / h crosses the whole model in one substep. Either means the solve has exploded.
HalfCheetah and Ant (h = 0.01 s, extent 8 m): 314 rad/s and 800 m/s. Under uniform random
actions, 100 episodes of CPU MuJoCo 4.0.1 with the XML solver peak at 25 rad/s (cheetah)
and 19 rad/s (ant), 8 % and 6 % of the bound; with the former 1-iteration ``fast``
settings the cheetah's joints reach 294 rad/s (94 %), the ant's 20 rad/s. ``qacc`` is not
bounded: it is integrated into ``qvel`` in the same substep (so a blow-up shows there),
and contact onsets legitimately reach |qacc| 2.8e3 (cheetah, XML solver; 3.6e4 with the
1-iteration settings).

If any substep exceeds the bound, or the final ``qpos``/``qvel``/``qacc`` is non-finite,
the new ``mjx.Data`` is discarded and the previous (finite, in-bound) one kept, so
observation, reward, cost and safety cost are computed from a state that passed the
check (for the locomotion tasks the step's velocity is then 0). The step sets
``info["diverged"]`` = 1 (and ``info["nan_state"]`` = 1 where the state was non-finite;
``nan_state`` implies ``diverged``) and the episode ends as **truncated**, not
terminated: a simulator failure is not a terminal state of the task, and calling it
terminal would give it value 0, which a cost-minimising learner (LAC on
``halfcheetah-cost``) would seek. Learners bootstrap from the kept state's observation.
As a last line, :func:`guard_signals` zeroes non-finite reward / cost / safety cost and
flags the step diverged too. The training loops count ``info["diverged"]``
(``train/diverged``, ``eval/diverged``).
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.base import f32

#: Solver variants: ``None`` keeps the XML's options (= CPU MuJoCo).
SOLVERS: dict[str, dict | None] = {
    "xml": None,
    "fast": {"solver": "NEWTON", "iterations": 2, "ls_iterations": 4},
}


class MissingPackageError(ImportError):
    """An asset-providing package (gymnasium, gymnasium-robotics) is not installed."""


def package_asset(package: str, pip_name: str, *parts: str) -> str:
    """Absolute path of an asset file inside an installed package.

    Args:
        package: import name, e.g. ``"gymnasium_robotics"``.
        pip_name: what to ``pip install`` if it is missing, e.g. ``"gymnasium-robotics"``.
        *parts: path inside the package, e.g. ``"envs", "assets", "fetch", "reach.xml"``.

    Raises:
        MissingPackageError: the package is not installed (the message names it).
        FileNotFoundError: the package is there but the file is not.
    """
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise MissingPackageError(
            f"this environment loads its MuJoCo model from the {pip_name!r} package, which is "
            f"not installed: pip install {pip_name}"
        )
    path = os.path.join(list(spec.submodule_search_locations)[0], *parts)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{pip_name} is installed but has no asset {path}")
    return path


def load_model(
    xml_path: str, solver: str = "xml", edit: Callable[[Any], None] | None = None
) -> tuple[Any, Any]:
    """Compile an MJCF file with CPU MuJoCo, apply edits, and ``mjx.put_model`` it.

    Args:
        xml_path: path of the MJCF file.
        solver: a key of :data:`SOLVERS`.
        edit: optional in-place edit of the ``mujoco.MjModel`` before ``put_model``.

    Returns:
        ``(mj_model, mjx_model)``: the (edited) CPU model and its MJX copy.

    Raises:
        ValueError: unknown solver variant.
    """
    import mujoco
    from mujoco import mjx

    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {sorted(SOLVERS)}, got {solver!r}")
    mj_model = mujoco.MjModel.from_xml_path(xml_path)
    opts = SOLVERS[solver]
    if opts is not None:
        mj_model.opt.solver = getattr(mujoco.mjtSolver, "mjSOL_" + opts["solver"])
        mj_model.opt.iterations = opts["iterations"]
        mj_model.opt.ls_iterations = opts["ls_iterations"]
    if edit is not None:
        edit(mj_model)
    return mj_model, mjx.put_model(mj_model)


class MjxTask:
    """A loaded MJX model with the helpers every task needs.

    Attributes:
        mj_model: the CPU ``mujoco.MjModel`` (after edits), for rendering and references.
        model: the ``mjx.Model``.
        frame_skip: physics substeps per env step.
        dt: env step length in seconds, ``frame_skip * opt.timestep``.
        ctrl_low, ctrl_high: ``[nu]`` actuator control ranges (float32 numpy).
        qvel_bound: ``[nv]`` divergence bound on ``|qvel|`` (:func:`velocity_bound`).
    """

    def __init__(
        self,
        xml_path: str,
        frame_skip: int,
        solver: str = "xml",
        edit: Callable[[Any], None] | None = None,
    ):
        from mujoco import mjx

        if frame_skip < 1:
            raise ValueError(f"frame_skip must be >= 1, got {frame_skip}")
        self.xml_path = xml_path
        self.solver = solver
        self.mj_model, self.model = load_model(xml_path, solver, edit)
        self.frame_skip = int(frame_skip)
        self.dt = float(self.mj_model.opt.timestep) * self.frame_skip
        self.ctrl_low = np.asarray(self.mj_model.actuator_ctrlrange[:, 0], np.float32)
        self.ctrl_high = np.asarray(self.mj_model.actuator_ctrlrange[:, 1], np.float32)
        self.qvel_bound = velocity_bound(self.mj_model)
        self._template = mjx.make_data(self.mj_model)

    def body_id(self, name: str) -> int:
        """Index of a body by name (raises ValueError if absent)."""
        return self._id("mjOBJ_BODY", name)

    def site_id(self, name: str) -> int:
        """Index of a site by name (raises ValueError if absent)."""
        return self._id("mjOBJ_SITE", name)

    def joint_qposadr(self, name: str) -> int:
        """qpos address of a joint by name."""
        return int(self.mj_model.jnt_qposadr[self._id("mjOBJ_JOINT", name)])

    def joint_dofadr(self, name: str) -> int:
        """qvel address of a joint by name."""
        return int(self.mj_model.jnt_dofadr[self._id("mjOBJ_JOINT", name)])

    def _id(self, kind: str, name: str) -> int:
        import mujoco

        i = mujoco.mj_name2id(self.mj_model, getattr(mujoco.mjtObj, kind), name)
        if i < 0:
            raise ValueError(f"{self.xml_path}: no {kind[6:].lower()} named {name!r}")
        return int(i)

    def init_data(self, qpos, qvel, **fields) -> Any:
        """An ``mjx.Data`` at ``(qpos, qvel)`` (plus e.g. ``mocap_pos``) after ``mjx.forward``.

        Mirrors gymnasium's ``set_state`` (which calls ``mj_forward``): positions,
        velocities and all derived kinematics are consistent; ``cfrc_ext`` is zero.
        """
        from mujoco import mjx

        data = self._template.replace(
            qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32), **fields
        )
        return mjx.forward(self.model, data)

    def physics(self, data: Any, ctrl: jax.Array) -> Any:
        """``frame_skip`` ``mjx.step`` calls with ``ctrl`` held (gymnasium ``do_simulation``)."""
        return self.checked_physics(data, ctrl)[0]

    def checked_physics(self, data: Any, ctrl: jax.Array) -> tuple[Any, jax.Array]:
        """:meth:`physics` plus whether any substep left the velocity bound.

        Returns:
            ``(data, exceeded)``; ``exceeded`` is a ``[]`` bool, true if after some substep
            ``|qvel| <= qvel_bound`` failed for a DOF (a NaN fails it too).
        """
        from mujoco import mjx

        data = data.replace(ctrl=ctrl.astype(jnp.float32))
        bound = jnp.asarray(self.qvel_bound)

        def substep(carry, _):
            d, exceeded = carry
            d = mjx.step(self.model, d)
            return (d, exceeded | ~jnp.all(jnp.abs(d.qvel) <= bound)), None

        init = (data, jnp.zeros((), bool))
        (data, exceeded), _ = jax.lax.scan(substep, init, None, length=self.frame_skip)
        return data, exceeded

    def rne_post(self, data: Any) -> Any:
        """``mj_rnePostConstraint``: fills ``cfrc_ext`` (gymnasium calls it after stepping)."""
        from mujoco import mjx

        return mjx.rne_postconstraint(self.model, data)


def velocity_bound(mj_model: Any) -> np.ndarray:
    """``[nv]`` float32 bound on ``|qvel|`` beyond which the physics counts as diverged.

    ``pi / h`` for rotational DOFs (hinge, ball, the last 3 of a free joint) and
    ``extent / h`` for translational ones (slide, the first 3 of a free joint), with
    ``h = opt.timestep`` and ``extent = stat.extent`` (module docstring: why).
    """
    import mujoco

    h = float(mj_model.opt.timestep)
    bound = np.full(int(mj_model.nv), np.pi / h)
    trans = float(mj_model.stat.extent) / h
    for j in range(int(mj_model.njnt)):
        adr, kind = int(mj_model.jnt_dofadr[j]), int(mj_model.jnt_type[j])
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            bound[adr : adr + 3] = trans
        elif kind == mujoco.mjtJoint.mjJNT_SLIDE:
            bound[adr] = trans
    return bound.astype(np.float32)


def guard_physics(prev: Any, new: Any, exceeded: jax.Array) -> tuple[Any, jax.Array, jax.Array]:
    """The module's physics failure policy: keep ``prev`` unless ``new`` is finite and in bound.

    Args:
        prev: the ``mjx.Data`` before the step (it passed this check, or is a reset state).
        new: the ``mjx.Data`` after the step.
        exceeded: ``[]`` bool from :meth:`MjxTask.checked_physics`.

    Returns:
        ``(data, nan_state, diverged)``: ``nan_state`` = non-finite qpos/qvel/qacc,
        ``diverged`` = ``nan_state | exceeded`` (the step was discarded).
    """
    finite = (
        jnp.all(jnp.isfinite(new.qpos))
        & jnp.all(jnp.isfinite(new.qvel))
        & jnp.all(jnp.isfinite(new.qacc))
    )
    diverged = ~finite | exceeded
    data = jax.tree.map(lambda a, b: jnp.where(diverged, a, b), prev, new)
    return data, ~finite, diverged


def guard_signals(reward, cost, safety_cost, diverged):
    """Zero any non-finite signal and flag the step diverged (the module's last line).

    Returns:
        ``(reward, cost, safety_cost, diverged)``, all finite.
    """
    signals = jnp.stack([jnp.asarray(x, jnp.float32) for x in (reward, cost, safety_cost)])
    finite = jnp.isfinite(signals)
    signals = jnp.where(finite, signals, 0.0)
    return signals[0], signals[1], signals[2], diverged | ~jnp.all(finite)


def site_linvel(task: MjxTask, data: Any, site: int) -> jax.Array:
    """World-frame linear velocity ``[3]`` of a site (``mj_objectVelocity``, flg_local=0).

    ``cvel`` holds ``[angular, linear]`` about the subtree com of the body's root; the
    linear velocity at point p is ``v + w x (p - c)``.
    """
    body = int(task.mj_model.site_bodyid[site])
    root = int(task.mj_model.body_rootid[body])
    w, v = data.cvel[body, :3], data.cvel[body, 3:]
    return v + jnp.cross(w, data.site_xpos[site] - data.subtree_com[root])


def control_from_action(key: jax.Array, task: MjxTask, action: jax.Array, params: Any) -> jax.Array:
    """Policy action in [-1, 1] -> the control the env receives (before MuJoCo's clamp).

    Linear map onto the actuators' ctrlrange, plus ``params.disturbance`` and Gaussian
    ``params.action_noise`` (std in control units; 0 = off), both in control units.
    """
    lo, hi = f32(task.ctrl_low), f32(task.ctrl_high)
    ctrl = lo + (jnp.clip(action, -1.0, 1.0) + 1.0) * 0.5 * (hi - lo)
    noise = params.action_noise * jax.random.normal(key, ctrl.shape, jnp.float32)
    return ctrl + params.disturbance + noise
