"""Host-side driver of a chunked trainer: compile once, run chunk by chunk, record.

After every compiled chunk it appends the chunk's evaluations to ``metrics.csv``, checks
for NaN, checkpoints (every ``checkpoint_secs``) and moves the progress bar; see
:func:`train_run`. Used by ``lyajax train`` and by experiment scripts.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lyajax import runs

# Compiled chunk programs, kept for the life of the process so that repeated in-process
# calls (tests, notebooks, --max-chunks then --resume) compile once. Keyed by the trainer
# object; the value holds a reference to it, so its id cannot be reused.
_COMPILED: dict[tuple, tuple] = {}


#: Environment variable that turns the persistent compilation cache on (``lyajax train``).
COMPILE_CACHE_ENV = "LYAJAX_COMPILE_CACHE"


def enable_compile_cache(path: str | Path) -> Path:
    """Keep compiled XLA programs in ``path`` across processes (JAX's persistent cache).

    A later process that builds the same program (same trainer settings, jax/jaxlib and
    XLA flags: JAX keys the cache on all of them) loads it instead of compiling: on the
    2-core CPU a small SAC run's compile went from 5.5 s to 1.3 s (lowering still runs;
    ``benchmarks/compile_time.py --cache``).

    Raises:
        ValueError: the directory cannot be created or written (the message names it).
    """
    import jax

    folder = Path(path).expanduser()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"compile cache {folder}: not a writable directory ({e})") from None
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return folder


class DivergedError(RuntimeError):
    """A metric became NaN or infinite; the message names the metric, seed and env step."""


def _agent_state(carry: Any) -> Any:
    """The agent part of a trainer carry (for ``params.npz``), else the whole carry."""
    for name in ("agent", "agent_state"):
        if hasattr(carry, name):
            return getattr(carry, name)
        if isinstance(carry, dict) and name in carry:
            return carry[name]
    return carry


def compile_chunks(trainer: Any, seeds: Sequence[int], chunk_evals: int, devices=None):
    """``(keys, template, init, run, compile_s)`` for ``vmap`` over ``seeds``.

    ``init`` is ``jit(vmap(trainer.init))``; ``run`` is ``vmap(run(., chunk_evals))``
    compiled ahead of time against ``template`` (``jax.eval_shape`` of init), so every
    chunk reuses one executable; ``compile_s`` is 0 when it came from the cache.
    ``devices`` (``None``, an int or ``"all"``): shard the seed axis over that many devices
    with :func:`lyajax.parallel.shard_seeds` (``None`` or 1: one device, no mesh).
    """
    import jax
    import jax.numpy as jnp

    keys = jax.vmap(jax.random.key)(jnp.asarray(list(seeds), dtype=jnp.uint32))
    cache_key = (id(trainer), len(seeds), chunk_evals, devices)
    if cache_key not in _COMPILED:
        template = jax.eval_shape(jax.vmap(trainer.init), keys)
        t0 = time.perf_counter()
        if devices in (None, 1, "1"):
            run = jax.jit(jax.vmap(lambda c: trainer.run(c, chunk_evals)))
            run = run.lower(template).compile()
            init = jax.jit(jax.vmap(trainer.init))
        else:
            from lyajax import parallel

            mesh = parallel.make_mesh(parallel.parse_devices(str(devices)))
            init = parallel.shard_seeds(trainer.init, mesh)
            run = parallel.shard_seeds(lambda c: trainer.run(c, chunk_evals), mesh)
            run.compile(template)
        _COMPILED[cache_key] = (trainer, template, init, run, time.perf_counter() - t0)
    _, template, init, run, compile_s = _COMPILED[cache_key]
    _COMPILED[cache_key] = (trainer, template, init, run, 0.0)
    return keys, template, init, run, compile_s


def train_run(
    run_dir: str | Path,
    trainer: Any,
    seeds: Sequence[int],
    *,
    chunk_evals: int = 1,
    resume: bool = False,
    checkpoint_secs: float = 60.0,
    max_chunks: int | None = None,
    progress: bool = True,
    desc: str = "",
    devices: Any = None,
) -> dict:
    """Drive ``trainer`` over ``seeds`` chunk by chunk, writing into ``run_dir``.

    ``run_dir/config.json`` must already exist. One compile of ``vmap(run(., chunk_evals))``
    serves every chunk. After each chunk: rows to ``metrics.csv`` (atomic rewrite), NaN
    check, checkpoint if ``checkpoint_secs`` passed since the last one (always after the
    last chunk and on Ctrl-C), progress update.

    Args:
        chunk_evals: evaluations per compiled call; must divide ``trainer.num_evals``.
        resume: continue from ``run_dir/checkpoint.npz`` (rows after it are recomputed).
        checkpoint_secs: minimum seconds between checkpoints (0: after every chunk).
        max_chunks: stop after this many chunks (resume later); None: run to the end.
        devices: ``None``/1 (one device), an int or ``"all"``: seeds sharded over devices.

    Returns:
        Summary: ``compile_s``, ``run_s``, ``evals_done``, ``finished``.

    Raises:
        DivergedError: a metric became NaN/inf; rows up to that chunk are kept.
        runs.CheckpointError: ``resume`` with a missing/corrupt/mismatched checkpoint.
    """
    run_dir = Path(run_dir)
    n_evals, spe = int(trainer.num_evals), int(trainer.steps_per_eval)
    if chunk_evals < 1 or n_evals % chunk_evals:
        raise ValueError(f"chunk_evals = {chunk_evals} must divide num_evals = {n_evals}")
    keys, template, init, run, compile_s = compile_chunks(trainer, seeds, chunk_evals, devices)
    print(f"compiled {desc} ({chunk_evals} eval(s) per call) in {compile_s:.1f} s", file=sys.stderr)
    log = runs.MetricsLog(run_dir / runs.METRICS, seeds)
    if resume:
        carry, meta = runs.load_checkpoint(run_dir / runs.CHECKPOINT, template)
        done = int(meta["evals_done"])
        log.load(done)
    else:
        carry, done = init(keys), 0
    loop = _Loop(run_dir, run, log, seeds, spe, chunk_evals, checkpoint_secs, (carry, done))
    bar = _progress(n_evals * spe, len(seeds), done * spe, progress, desc)
    t0 = time.perf_counter()
    try:
        chunks = 0
        while loop.done < n_evals and (max_chunks is None or chunks < max_chunks):
            loop.step(final=loop.done + chunk_evals == n_evals)
            bar.update(loop.done * spe, loop.last)
            chunks += 1
    except KeyboardInterrupt:
        loop.save()
        bar.write(f"interrupted at env step {loop.done * spe}; resume with --resume {run_dir}")
        raise
    finally:
        bar.close()
    finished = loop.done == n_evals
    if finished:
        runs.save_params(run_dir / runs.PARAMS, _agent_state(loop.state[0]))
    return {"compile_s": compile_s, "run_s": time.perf_counter() - t0,
            "evals_done": loop.done, "finished": finished}  # fmt: skip


class _Loop:
    """Host side of one chunk: metrics rows, NaN check, checkpoint (see :func:`train_run`)."""

    def __init__(self, run_dir, run, log, seeds, spe, chunk_evals, checkpoint_secs, state):
        self.run_dir, self.run, self.log, self.seeds = run_dir, run, log, list(seeds)
        self.spe, self.chunk_evals, self.checkpoint_secs = spe, chunk_evals, checkpoint_secs
        self.state = state  # (carry, evals done): replaced in ONE assignment (Ctrl-C safe)
        self.saved = state[1]
        self.last_save = time.perf_counter()
        self.last: dict = {}

    @property
    def done(self) -> int:
        return self.state[1]

    def step(self, final: bool) -> None:
        """Run one compiled chunk, record it, advance ``state``, checkpoint if due."""
        new_carry, metrics = self.run(self.state[0])
        m = runs.flatten_metrics(metrics)  # the one host sync per chunk
        steps = [(self.done + j + 1) * self.spe for j in range(self.chunk_evals)]
        if "env_steps" in m:  # the trainer's own count is authoritative (same for all seeds)
            steps = [int(x) for x in m.pop("env_steps")[0]]
        self.log.append(m, steps)
        self.log.flush()
        bad = runs.first_nan(m, self.seeds, steps)
        if bad is not None:
            raise DivergedError(
                f"metric {bad[0]} became non-finite for seed {bad[1]} at env step {bad[2]}; "
                f"stopped: {self.run_dir / runs.METRICS} keeps every row so far, the last "
                f"checkpoint is at env step {self.saved * self.spe}"
            )
        self.last = m
        self.state = (new_carry, self.done + self.chunk_evals)
        if final or time.perf_counter() - self.last_save >= self.checkpoint_secs:
            self.save()

    def save(self) -> None:
        """Checkpoint the current carry if it is newer than the last checkpoint."""
        carry, done = self.state
        if done > self.saved:
            runs.save_checkpoint(self.run_dir / runs.CHECKPOINT, carry, {"evals_done": done})
            self.saved, self.last_save = done, time.perf_counter()


def _progress(total: int, num_seeds: int, initial: int, enabled: bool, desc: str):
    from lyajax.progress import Progress

    return Progress(total, num_seeds, initial=initial, enabled=enabled, desc=desc)
