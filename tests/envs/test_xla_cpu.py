"""The XLA:CPU batched-LAPACK hang workaround (``envs_jax.xla_cpu``; README "Known problems")."""

import os
import subprocess
import sys

import pytest

from envs_jax import xla_cpu

#: Loop length and limit of the regression check. Without the flag the loop below blocked
#: within 20 s (at 0 % CPU) in every run on the 2-core machine; with it, ~8 loops/s.
LOOPS, LIMIT_S = 150, 240

LOOP = f"""
import jax
import envs_jax
env, params = envs_jax.make("halfcheetah-safe-fast")
n = 1024
@jax.jit
def run(key):
    k1, k2, k3 = jax.random.split(key, 3)
    st = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k1, n), params)
    a = jax.random.uniform(k2, (n, env.action_size), minval=-1.0, maxval=1.0)
    nxt = jax.vmap(env.step, in_axes=(0, 0, 0, None))(jax.random.split(k3, n), st, a, params)
    return nxt.obs.sum()
for i in range({LOOPS}):
    run(jax.random.key(i)).block_until_ready()
print("done")
"""


def test_apply_adds_the_flag_once(monkeypatch):
    monkeypatch.setattr(xla_cpu, "_cpu_backend_exists", lambda: False)
    monkeypatch.delenv(xla_cpu.OPT_OUT, raising=False)
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
    assert xla_cpu.apply() and xla_cpu.apply()
    assert os.environ["XLA_FLAGS"].split() == [
        "--xla_force_host_platform_device_count=2",
        xla_cpu.FLAG,
    ]


def test_users_own_setting_and_opt_out_are_kept(monkeypatch):
    own = f"{xla_cpu.OPTION}=true"
    monkeypatch.delenv(xla_cpu.OPT_OUT, raising=False)
    monkeypatch.setenv("XLA_FLAGS", own)
    assert xla_cpu.apply() and os.environ["XLA_FLAGS"] == own
    monkeypatch.setenv(xla_cpu.OPT_OUT, "1")
    monkeypatch.setenv("XLA_FLAGS", "")
    assert not xla_cpu.apply() and os.environ["XLA_FLAGS"] == ""


def test_apply_warns_if_the_cpu_backend_already_exists(monkeypatch):
    monkeypatch.setattr(xla_cpu, "_cpu_backend_exists", lambda: True)
    monkeypatch.delenv(xla_cpu.OPT_OUT, raising=False)
    monkeypatch.setenv("XLA_FLAGS", "")
    with pytest.warns(RuntimeWarning, match="does not take effect"):
        assert xla_cpu.apply()


def test_importing_envs_jax_sets_the_flag_in_a_fresh_process():
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", xla_cpu.OPT_OUT)}
    code = "import os, envs_jax; print(os.environ['XLA_FLAGS'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == [xla_cpu.FLAG]


@pytest.mark.slow
def test_vmapped_mjx_reset_and_step_loop_does_not_hang():
    """The loop that blocked forever without the flag finishes (fresh process, CPU)."""
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", xla_cpu.OPT_OUT)}
    env["JAX_PLATFORMS"] = "cpu"
    try:
        out = subprocess.run(
            [sys.executable, "-c", LOOP], env=env, capture_output=True, text=True, timeout=LIMIT_S
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{LOOPS} vmapped MJX reset+step calls did not finish in {LIMIT_S} s (hang)")
    assert out.returncode == 0 and out.stdout.splitlines()[-1] == "done", out.stderr[-3000:]
