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
from typing import Any, NamedTuple

from lyajax import checkpoints, loggers, runs, stopping
from lyajax.fingerprint import check_fingerprint
from lyajax.train import divergence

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


def seed_keys_and_template(trainer: Any, seeds: Sequence[int]):
    """``(keys, template)``: one PRNG key per seed, and ``jax.eval_shape`` of the vmapped
    init (the carry's structure, dtypes and shapes; traced, not compiled)."""
    import jax
    import jax.numpy as jnp

    if hasattr(trainer, "inputs"):  # a swept trainer (lyajax.sweep): grid points x seeds
        keys = trainer.inputs(seeds)
    else:
        keys = jax.vmap(jax.random.key)(jnp.asarray(list(seeds), dtype=jnp.uint32))
    cache_key = (id(trainer), len(seeds))
    if cache_key not in _TEMPLATES:
        _TEMPLATES[cache_key] = (trainer, jax.eval_shape(jax.vmap(trainer.init), keys))
    return keys, _TEMPLATES[cache_key][1]


_TEMPLATES: dict[tuple, tuple] = {}


def compile_chunks(trainer: Any, seeds: Sequence[int], chunk_evals: int, devices=None):
    """``(keys, template, init, run, compile_s)`` for ``vmap`` over ``seeds``.

    ``init`` is ``jit(vmap(trainer.init))``; ``run`` is ``vmap(run(., chunk_evals))``
    compiled ahead of time against ``template`` (``jax.eval_shape`` of init), so every
    chunk reuses one executable; ``compile_s`` is 0 when it came from the cache.
    ``devices`` (``None``, an int or ``"all"``): shard the seed axis over that many devices
    with :func:`lyajax.parallel.shard_seeds` (``None`` or 1: one device, no mesh).
    """
    import jax

    keys, template = seed_keys_and_template(trainer, seeds)
    cache_key = (id(trainer), len(seeds), chunk_evals, devices)
    if cache_key not in _COMPILED:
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


def restore(run_dir: Path, template: Any, fingerprint: dict | None) -> tuple[Any, int] | None:
    """The checkpointed ``(carry, evals_done)`` of ``run_dir``, checked before any compile.

    Order: the checkpoint's recorded fingerprint against ``fingerprint`` (the field that
    differs is named), then every member's CRC, the tree structure and each leaf's
    dtype/shape. ``None`` if no checkpoint was written yet (the run starts from step 0,
    which reproduces the same numbers).

    Raises:
        checkpoints.CheckpointError: unreadable, corrupt, or of another run (message names it).
    """
    path = run_dir / runs.CHECKPOINT
    if not path.is_file():
        return None
    meta = checkpoints.read_checkpoint_meta(path)
    if fingerprint is not None:
        check_fingerprint(meta.get("fingerprint"), fingerprint, f"checkpoint {path}")
    carry, meta = checkpoints.load_checkpoint(path, template)
    return carry, int(meta["evals_done"])


def train_run(
    run_dir: str | Path,
    trainer: Any,
    seeds: Sequence[int],
    *,
    chunk_evals: int = 1,
    resume: bool = False,
    checkpoint_secs: float = 60.0,
    max_chunks: int | None = None,
    deadline: float | None = None,
    progress: bool = True,
    desc: str = "",
    devices: Any = None,
    fingerprint: dict | None = None,
    logger: Sequence[str] = ("csv",),
) -> dict:
    """Drive ``trainer`` over ``seeds`` chunk by chunk, writing into ``run_dir``.

    ``run_dir/config.json`` must already exist. One compile of ``vmap(run(., chunk_evals))``
    serves every chunk. After each chunk: rows to ``metrics.csv`` (atomic rewrite), NaN
    check, checkpoint if ``checkpoint_secs`` passed since the last one, progress update.
    Each call appends its summary to ``timing.json``, however it ends (but divergence).
    A checkpoint is always written when the loop ends for any reason but divergence: the
    last chunk, ``max_chunks``, ``deadline``, or a stop signal (:mod:`lyajax.stopping`).

    Args:
        chunk_evals: evaluations per compiled call; must divide ``trainer.num_evals``.
        resume: continue from ``run_dir/checkpoint.npz`` (rows after it are recomputed;
            no checkpoint yet: start again from step 0).
        checkpoint_secs: minimum seconds between checkpoints (0: after every chunk).
        max_chunks: stop after this many chunks (>= 1; resume later); None: run to the end.
        deadline: a ``time.monotonic()`` value; no chunk is started that would not end
            (with its checkpoint) before it.
        devices: ``None``/1 (one device), an int or ``"all"``: seeds sharded over devices.
        fingerprint: what shapes the run (stored in the checkpoint; on resume the stored
            one must equal it, checked before compiling).
        logger: :func:`lyajax.loggers.parse` names; ``tensorboard`` / ``wandb`` get every
            ``metrics.csv`` row too (:mod:`lyajax.loggers`).

    Returns:
        Summary: ``compile_s``, ``run_s``, ``evals_done``, ``finished``, ``stopped_by``
        (``None``, ``"--max-chunks"`` or ``"--time-limit"``).

    Raises:
        DivergedError: a metric became NaN/inf; rows up to that chunk are kept.
        checkpoints.CheckpointError: ``resume`` with a corrupt or mismatched checkpoint.
        stopping.Stopped: a stop signal; the checkpoint is written first.
    """
    run_dir = Path(run_dir)
    n_evals = int(trainer.num_evals)
    if chunk_evals < 1 or n_evals % chunk_evals:
        raise ValueError(f"chunk_evals = {chunk_evals} must divide num_evals = {n_evals}")
    if max_chunks is not None and max_chunks < 1:
        raise ValueError(f"--max-chunks = {max_chunks} must be >= 1 (or left out: run to the end)")
    runs.remove_stale_temps(run_dir)
    opts = _Options(
        chunk_evals, resume, checkpoint_secs, max_chunks, progress, desc, devices, tuple(logger)
    )
    with stopping.StopGuard() as guard:
        try:
            budget = stopping.Budget(deadline)
            return _drive(run_dir, trainer, seeds, opts, budget, fingerprint, guard)
        except stopping.Stopped as e:
            if not guard.reported:
                print(
                    f"stopped by {e} before the first chunk; nothing to checkpoint; "
                    f"'{runs.resume_command(run_dir)}' starts it again",
                    file=sys.stderr,
                )
            raise


def _members(trainer: Any, seeds: Sequence[int]) -> tuple[list[int], list[int] | None]:
    """Each vmapped member's seed, and its grid point for a swept trainer (else None)."""
    if hasattr(trainer, "member_seeds"):
        return trainer.member_seeds(seeds), trainer.member_points(len(seeds))
    return list(seeds), None


class _Options(NamedTuple):
    chunk_evals: int
    resume: bool
    checkpoint_secs: float
    max_chunks: int | None
    progress: bool
    desc: str
    devices: Any
    logger: tuple = ("csv",)


def _drive(run_dir, trainer, seeds, opts: _Options, budget, fingerprint, guard) -> dict:
    """The body of :func:`train_run`: restore, compile, loop, always checkpoint at the end."""
    n_evals, spe = int(trainer.num_evals), int(trainer.steps_per_eval)
    keys, template = seed_keys_and_template(trainer, seeds)
    chunk_evals, max_chunks, desc = opts.chunk_evals, opts.max_chunks, opts.desc
    restored = restore(run_dir, template, fingerprint) if opts.resume else None
    if opts.resume and restored is None:
        print(f"{run_dir}: no checkpoint yet; starting again from env step 0", file=sys.stderr)
    members, points = _members(trainer, seeds)
    log = runs.MetricsLog(run_dir / runs.METRICS, members, sweep=points)
    if restored is not None:
        log.load(restored[1])  # before compiling: a missing or short metrics.csv fails now
    if restored is not None and restored[1] == n_evals:  # finished: nothing to compile
        print(f"{run_dir}: already finished; nothing to train", file=sys.stderr)
        checkpoints.save_params(run_dir / runs.PARAMS, _agent_state(restored[0]))
        return _timing(run_dir, 0.0, None, n_evals, True, None)
    last = log.rows[-1][1] if log.rows else None  # env_steps of the last row kept
    sink = loggers.open_loggers(opts.logger, run_dir, resume=opts.resume, last_step=last)
    keys, template, init, run, compile_s = compile_chunks(trainer, seeds, chunk_evals, opts.devices)
    print(f"compiled {desc} ({chunk_evals} eval(s) per call) in {compile_s:.1f} s", file=sys.stderr)
    if restored is not None:
        carry, done = restored
    else:
        carry, done = init(keys), 0
    loop = _Loop(run_dir, run, log, members, spe, chunk_evals, opts.checkpoint_secs, (carry, done))
    loop.guard, loop.budget, loop.fingerprint = guard, budget, fingerprint
    loop.note_checkpoint()
    loop.sink = sink
    bar = _progress(n_evals * spe, len(members), done * spe, opts.progress, desc)
    t0 = time.perf_counter()
    try:
        stopped_by = _chunks(loop, bar, n_evals, max_chunks, budget)
    except KeyboardInterrupt as e:
        guard.stopping = True  # a second signal must not tear the checkpoint below
        loop.save()
        guard.reported = True
        what = f"stopped by {e}" if isinstance(e, stopping.Stopped) else "interrupted"
        _timing(run_dir, compile_s, t0, loop.saved, False, what.removeprefix("stopped by "))
        bar.write(
            f"{what} at env step {loop.done * spe}; checkpoint at env step "
            f"{loop.saved * spe}; resume with: {runs.resume_command(run_dir)}"
        )
        raise
    finally:
        bar.close()
        sink.close()
    finished = loop.done == n_evals
    if finished:
        checkpoints.save_params(run_dir / runs.PARAMS, _agent_state(loop.state[0]))
    return _timing(run_dir, compile_s, t0, loop.done, finished, stopped_by)


def _timing(run_dir, compile_s, t0, evals_done, finished, stopped_by) -> dict:
    """The invocation's summary (``t0``: the loop's start, ``None`` if none ran), also
    appended to ``run_dir/timing.json``: every exit records it, a stop signal's too."""
    run_s = 0.0 if t0 is None else time.perf_counter() - t0
    summary = {"compile_s": compile_s, "run_s": run_s, "evals_done": evals_done,
               "finished": finished, "stopped_by": stopped_by}  # fmt: skip
    runs.record_timing(run_dir, summary)
    return summary


def _chunks(loop: _Loop, bar, n_evals: int, max_chunks: int | None, budget) -> str | None:
    """Run chunks to the end, ``max_chunks`` or the budget; checkpoint; say which stopped it."""
    stopped_by, chunks = None, 0
    while loop.done < n_evals:
        if max_chunks is not None and chunks >= max_chunks:
            stopped_by = "--max-chunks"
            break
        if not budget.next_chunk_fits():
            stopped_by = "--time-limit"
            break
        t_chunk = budget.clock()
        loop.step(final=loop.done + loop.chunk_evals == n_evals)
        budget.record_chunk(budget.clock() - t_chunk)
        bar.update(loop.done * loop.spe, loop.last)
        chunks += 1
    loop.save()
    return stopped_by


class _Loop:
    """Host side of one chunk: metrics rows, NaN check, checkpoint (see :func:`train_run`)."""

    def __init__(self, run_dir, run, log, seeds, spe, chunk_evals, checkpoint_secs, state):
        self.run_dir, self.run, self.log, self.seeds = run_dir, run, log, list(seeds)
        self.spe, self.chunk_evals, self.checkpoint_secs = spe, chunk_evals, checkpoint_secs
        self.state = state  # (carry, evals done): replaced in ONE assignment (Ctrl-C safe)
        self.saved = state[1]
        self.last_save = time.perf_counter()
        self.last: dict = {}
        self.guard = stopping.StopGuard()  # train_run sets the active guard and budget
        self.budget = stopping.Budget(None)
        self.fingerprint: dict | None = None
        self.sink = loggers.Loggers()  # extra loggers beside metrics.csv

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
        self.sink.log_chunk(self.log, m, steps)
        bad = runs.first_nan(m, self.seeds, steps)
        if bad is not None:
            where = (
                f"the last checkpoint is at env step {self.saved * self.spe}"
                if self.saved
                else "no checkpoint had been written yet"
            )
            raise DivergedError(
                f"metric {bad[0]} became non-finite for seed {bad[1]} at env step {bad[2]}; "
                f"stopped: {self.run_dir / runs.METRICS} keeps every row so far, {where}"
            )
        too_many = divergence.rate_error(m, self.seeds, steps, self.spe, self.run_dir)
        if too_many:  # diverged physics above 1 % of a chunk's steps (lyajax.train.divergence)
            raise DivergedError(f"{too_many}; stopped: {self.run_dir / runs.METRICS} has every row")
        self.last = m
        self.state = (new_carry, self.done + self.chunk_evals)
        if final or time.perf_counter() - self.last_save >= self.checkpoint_secs:
            self.save()

    def save(self) -> None:
        """Checkpoint the current carry if it is newer than the last checkpoint.

        Stop signals wait until the file is complete (:meth:`stopping.StopGuard.critical`).
        """
        carry, done = self.state
        if done > self.saved:
            t0 = self.budget.clock()
            meta = {"evals_done": done, "fingerprint": self.fingerprint}
            with self.guard.critical():
                checkpoints.save_checkpoint(self.run_dir / runs.CHECKPOINT, carry, meta)
                self.saved, self.last_save = done, time.perf_counter()
            self.budget.record_save(self.budget.clock() - t0)
            self.note_checkpoint()

    def note_checkpoint(self) -> None:
        """Tell the guard what an immediate exit keeps (:class:`stopping.StopGuard`)."""
        if self.saved:
            self.guard.exit_note = (
                f"the checkpoint at env step {self.saved * self.spe} is kept; resume with: "
                + runs.resume_command(self.run_dir)
            )


def _progress(total: int, num_seeds: int, initial: int, enabled: bool, desc: str):
    from lyajax.progress import Progress

    return Progress(total, num_seeds, initial=initial, enabled=enabled, desc=desc)
