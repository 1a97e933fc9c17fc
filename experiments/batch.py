"""A list of experiment jobs run within one time budget, with a bundle of their results.

``python -m experiments.batch JOBS --time-limit S [--parallel N] [--bundle OUT.tgz]``

``JOBS`` is a text file, one job per line (``#`` starts a comment):

- ``MODULE [ARGS]``: ``python -m experiments.MODULE --stage train ARGS`` (e.g.
  ``mdp_cartpole --runs lac-value``), for the learning-curve modules (the figure modules,
  ``pong_safe``, ``parallel_envs``);
- ``train OUT [ARGS]``: ``python -m lyajax train --out OUT ARGS``, or ``--resume OUT`` when
  ``OUT`` holds a run already;
- ``run MODULE [ARGS]``: ``python -m experiments.MODULE ARGS`` for the other experiment
  scripts (``crm_cost``, ``reduction``, ``table_5_4``), which have no ``--time-limit`` and no
  checkpoint: it runs in turn with the training jobs, is started only with at least
  ``--min-seconds`` left, and is stopped (recorded ``"stopped": "time limit"``) if it still
  runs when the training share of the budget ends, so put it where a whole run fits;
- ``certify RUN_DIR [ARGS]`` and ``report MODULE [ARGS]``: run after every training job, one
  at a time (``report`` is ``--stage report``).

A training line may start with ``~S``, the seconds the job needs to finish (``~700
ablation_constraint --runs lsac``): such a job is started only while at least ``S`` seconds
of the training budget are left, else skipped and recorded, and the next lines get their
turn. Use it where a run stopped part-way is lost, as an off-policy run whose checkpoint
(it holds the replay buffer) cannot be carried off the machine it ran on. ``--dry-run``
replays the schedule on those estimates: when each job would start, or that it would be
skipped, so that the order, ``--parallel``, ``--reserve`` and the budget can be chosen to
pack a machine's time before it is asked for.

Training jobs run ``--parallel`` at a time (default 1, or one per card of ``--gpus``) in
file order, each with
``--time-limit`` set to what is left of the batch's budget less ``--reserve`` (kept for the
certify and report jobs), so every run stops with a checkpoint before the budget ends; a job
whose turn comes with less than ``--min-seconds`` (or its ``~S``) left is skipped and
recorded as such. ``batch.json`` gets ``"finished": true`` once the whole batch is done
(the bundle written), for a caller that waits on a batch started in the background. Run
them one at a time unless the jobs are small: on one NVIDIA H200 (2026-12-25), seven
off-policy CartPole programs of 10 seeds each at once reached about the same total env steps
per second as two at once (training logs, not a benchmark), so concurrency only spread the
same throughput over more unfinished runs.

On a machine of several GPUs, ``--gpus 0-7`` (or ``0,1``) gives every training job a card of
its own (``CUDA_VISIBLE_DEVICES``), taken when it starts and handed on when it ends; without
it all jobs share what the machine shows them.

``experiments/jobs/classic.txt`` and ``mujoco.txt`` list every figure module at its thesis
budget. Each job's output goes to ``LOGS/<n>_<name>.log``; ``LOGS/batch.json`` records per job the
command, exit status, start and wall seconds (rewritten after every job, so a killed batch
keeps what finished). ``--bundle`` writes a ``.tar.gz`` of the run folders the jobs name
(``--root`` of a module job, else ``runs/<module>`` and ``runs/<module>_*``; ``OUT`` of
train jobs), the files under ``experiments/results`` that the batch wrote (a ``run`` job's
results, the reports) and the logs, without the ``*.npz`` weight and checkpoint files,
which are large: what a report, a plot or the RESULTS tables need.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import subprocess
import sys
import tarfile
import time
from pathlib import Path

TRAIN_KINDS = ("module", "train", "run")
RESULTS = Path("experiments/results")
AFTER_KINDS = ("certify", "report")


@dataclasses.dataclass(frozen=True)
class Job:
    """One line of a jobs file."""

    line: int
    kind: str  # module, train, run, certify or report
    name: str  # the module, or the run directory
    args: tuple[str, ...]
    needs: float | None = None  # seconds to finish (a ``~S`` prefix), training jobs only

    def skip_reason(self, limit: float, min_seconds: float) -> str | None:
        """Why this training job is not started with ``limit`` seconds left, or None: the
        one rule of the runner and of :func:`plan`."""
        if limit < min_seconds:
            return "too little time left"
        if self.needs is not None and limit < self.needs:
            return f"needs ~{self.needs:.0f} s, {limit:.0f} s left"
        return None

    def command(self, time_limit: float | None) -> list[str]:
        """The command line of this job (``time_limit`` for training jobs)."""
        py = [sys.executable, "-m"]
        limit = ["--time-limit", f"{time_limit:.0f}"] if time_limit is not None else []
        if self.kind == "module":
            return [*py, f"experiments.{self.name}", "--stage", "train", *self.args, *limit]
        if self.kind == "run":
            return [*py, f"experiments.{self.name}", *self.args]
        if self.kind == "report":
            return [*py, f"experiments.{self.name}", "--stage", "report", *self.args]
        if self.kind == "certify":
            return [*py, "lyajax", "certify", self.name, *self.args]
        resume = (Path(self.name) / "config.json").is_file()
        start = ["--resume", self.name] if resume else ["--out", self.name, *self.args]
        return [*py, "lyajax", "train", *start, "--no-progress", *limit]

    def run_dirs(self) -> list[Path]:
        """The run folders this job writes (for the bundle)."""
        if self.kind in ("train", "certify"):
            return [Path(self.name)]
        if self.kind == "run":
            return []  # its files are in experiments/results
        if "--root" in self.args:
            return [Path(self.args[self.args.index("--root") + 1])]
        found = Path("runs").glob(f"{self.name}*")  # runs/<name>[_quick|_4x100000|...]
        return sorted(p for p in found if p.name == self.name or p.name.startswith(f"{self.name}_"))

    @property
    def label(self) -> str:
        return f"{self.line:02d}_{self.kind}_{self.name}".replace("/", "_")


def _scripts() -> dict[str, str]:
    """The scripts of ``experiments/`` (files with a ``__main__`` guard) and their text."""
    here = Path(__file__).resolve().parent
    texts = {p.stem: p.read_text() for p in here.glob("*.py")}
    return {
        name: t for name, t in texts.items() if '__name__ == "__main__"' in t and name != "batch"
    }


def known_modules() -> set[str]:
    """The experiment modules a job line may name: the learning-curve modules, whose command
    line (:mod:`experiments.learning`) has the ``--stage`` and ``--time-limit`` a job uses."""
    marks = ("from experiments.learning import main", "learning.main(")
    return {name for name, text in _scripts().items() if any(m in text for m in marks)}


def script_modules() -> set[str]:
    """The experiment modules a ``run`` line may name: every script of ``experiments/``."""
    return set(_scripts())


def parse_jobs(text: str) -> list[Job]:
    """The jobs of a jobs file.

    Raises:
        ValueError: a line without a target, or naming an unknown module (message names the
            line).
    """
    modules, scripts = known_modules(), script_modules()
    jobs = []
    for n, raw in enumerate(text.splitlines(), start=1):
        words = shlex.split(raw, comments=True)
        if not words:
            continue
        needs = None
        if words[0].startswith("~"):
            needs = _seconds(words[0][1:], n, raw)
            words = words[1:]
            if not words or words[0] in AFTER_KINDS:
                raise ValueError(f"line {n}: '~S' goes before a training job: {raw.strip()!r}")
        head, rest = words[0], tuple(words[1:])
        if head in ("train", "run", "certify", "report"):
            if not rest:
                raise ValueError(f"line {n}: '{head}' needs a target: {raw.strip()!r}")
            kind, name, args = head, rest[0], rest[1:]
        else:
            kind, name, args = "module", head, rest
        if kind in ("module", "report") and name not in modules:
            raise ValueError(
                f"line {n}: unknown experiment module {name!r}; known: {', '.join(sorted(modules))}"
            )
        if kind == "run" and name not in scripts:
            raise ValueError(
                f"line {n}: unknown experiment script {name!r}; known: {', '.join(sorted(scripts))}"
            )
        jobs.append(Job(n, kind, name, args, needs))
    if not jobs:
        raise ValueError("the jobs file holds no job")
    return jobs


def _seconds(text: str, n: int, raw: str) -> float:
    """The ``S`` of a ``~S`` prefix (positive seconds)."""
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0:
        raise ValueError(
            f"line {n}: '~{text}' is not a positive number of seconds: {raw.strip()!r}"
        )
    return value


def write_record(logs: Path, record: dict) -> None:
    """``batch.json``, replaced whole after every job."""
    tmp = logs / "batch.json.tmp"
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(logs / "batch.json")


def written_results(since: float) -> list[Path]:
    """The files under ``experiments/results`` modified at or after ``since`` (epoch s)."""
    if not RESULTS.is_dir():
        return []
    return sorted(p for p in RESULTS.rglob("*") if p.is_file() and p.stat().st_mtime >= since)


def bundle(path: Path, jobs: list[Job], logs: Path, since: float | None = None) -> list[str]:
    """A ``.tar.gz`` of the jobs' run folders, the logs and (with ``since``, epoch seconds)
    the results files written since then; ``*.npz`` left out. Returns what it holds."""
    folders = sorted({d for j in jobs for d in j.run_dirs() if d.is_dir()} | {logs})
    files = [f for f in written_results(since) if f.suffix != ".npz"] if since is not None else []
    with tarfile.open(path, "w:gz") as tar:
        for folder in folders:
            tar.add(folder, filter=lambda t: None if t.name.endswith(".npz") else t)
        for f in files:
            tar.add(f)
    return [str(f) for f in [*folders, *files]]


class Runner:
    """Starts the jobs, keeps the budget, writes the record."""

    def __init__(self, args: argparse.Namespace, jobs: list[Job]):
        self.args, self.jobs = args, jobs
        self.t0 = time.monotonic()
        self.started = time.time()
        self.logs = Path(args.logs)
        self.logs.mkdir(parents=True, exist_ok=True)
        self.record = {
            "time_limit_s": args.time_limit,
            "parallel": args.parallel,
            "gpus": args.gpus,
            "jobs": [],
        }

    def left(self) -> float:
        return self.args.time_limit - (time.monotonic() - self.t0)

    def start(
        self, job: Job, limit: float | None, gpu: str | None = None
    ) -> tuple[subprocess.Popen, dict]:
        cmd = job.command(limit)
        env = dict(os.environ)
        if gpu is not None:
            env["CUDA_VISIBLE_DEVICES"] = gpu
        elif self.args.parallel > 1 and job.kind in TRAIN_KINDS:  # jobs share the card(s)
            env.setdefault("XLA_PYTHON_CLIENT_MEM_FRACTION", f"{0.9 / self.args.parallel:.2f}")
        log = open(self.logs / f"{job.label}.log", "w")  # noqa: SIM115 (closed in finish)
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        entry = {"line": job.line, "command": shlex.join(["python", *cmd[1:]]), "log": log.name}
        entry |= {"start_s": round(time.monotonic() - self.t0, 1), "rc": None, "_log": log}
        if gpu is not None:
            entry["gpu"] = gpu
        if job.kind == "run" and limit is not None:  # no --time-limit of its own
            entry["_deadline"] = time.monotonic() + limit
        return proc, entry

    def stop_if_late(self, proc: subprocess.Popen, entry: dict) -> None:
        """Stop a ``run`` job still running past its share of the budget."""
        if proc.poll() is None and time.monotonic() > entry.get("_deadline", float("inf")):
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
            entry["stopped"] = "time limit"

    def finish(self, proc: subprocess.Popen, entry: dict) -> None:
        entry["rc"] = proc.wait()
        entry.pop("_log").close()
        entry.pop("_deadline", None)
        entry["wall_s"] = round(time.monotonic() - self.t0 - entry["start_s"], 1)
        self.record["jobs"].append(entry)
        write_record(self.logs, self.record)
        print(f"[{entry['wall_s']:7.1f} s] rc {entry['rc']}: {entry['command']}", flush=True)

    def skip(self, job: Job, why: str) -> None:
        self.record["jobs"].append({"line": job.line, "skipped": why})
        write_record(self.logs, self.record)
        print(f"skipped ({why}): line {job.line}", flush=True)

    def run_training(self) -> None:
        queue = [j for j in self.jobs if j.kind in TRAIN_KINDS]
        free = list(self.args.gpus or [])  # cards not taken by a running job
        running: list[tuple[subprocess.Popen, dict]] = []
        while queue or running:
            while queue and len(running) < self.args.parallel:
                job = queue.pop(0)
                limit = self.left() - self.args.reserve
                why = job.skip_reason(limit, self.args.min_seconds)
                if why is not None:
                    self.skip(job, why)
                    continue
                running.append(self.start(job, limit, free.pop(0) if free else None))
            if running:
                for r in running:
                    self.stop_if_late(*r)
                done = [r for r in running if r[0].poll() is not None]
                for r in done:
                    running.remove(r)
                    if "gpu" in r[1]:
                        free.append(r[1]["gpu"])
                    self.finish(*r)
                if not done:
                    time.sleep(1.0)

    def run_after(self) -> None:
        for job in (j for j in self.jobs if j.kind in AFTER_KINDS):
            if self.left() < 1:
                self.skip(job, "too little time left")
                continue
            self.finish(*self.start(job, None))


def gpu_list(text: str) -> list[str]:
    """``0-3`` or ``0,2,5``: the card indices, as ``CUDA_VISIBLE_DEVICES`` takes them."""
    cards: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            cards += range(int(lo), int(hi or lo) + 1)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of card numbers: {text!r}") from None
    if not cards or min(cards) < 0 or len(set(cards)) != len(cards):
        raise argparse.ArgumentTypeError(f"not a list of distinct card numbers >= 0: {text!r}")
    return [str(c) for c in cards]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m experiments.batch",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Job lines: MODULE [ARGS] | train OUT [ARGS] | run SCRIPT [ARGS] | "
        "certify RUN_DIR [ARGS] | report MODULE [ARGS]",
    )
    p.add_argument("jobs", type=Path, help="the jobs file")
    p.add_argument("--time-limit", type=float, required=True, metavar="S", help="whole budget")
    p.add_argument(
        "--parallel",
        type=int,
        help="training jobs at once (default 1, or the number of --gpus)",
    )
    p.add_argument(
        "--gpus",
        type=gpu_list,
        metavar="LIST",
        help="cards to give out, one per training job (0-7, 0,2,3)",
    )
    p.add_argument(
        "--reserve", type=float, default=60.0, metavar="S", help="kept for certify/report jobs"
    )
    p.add_argument(
        "--min-seconds",
        type=float,
        default=60.0,
        metavar="S",
        help="skip a training job with less time than this left",
    )
    p.add_argument("--logs", default="runs/batch-logs", help="folder of the logs and batch.json")
    p.add_argument("--bundle", type=Path, help="write the results (no .npz) to this .tar.gz")
    p.add_argument(
        "--dry-run", action="store_true", help="print the jobs' commands in order, run nothing"
    )
    return p


def plan(jobs: list[Job], args: argparse.Namespace) -> dict[int, float | str]:
    """When each training job would start (seconds into the batch), or why it would be
    skipped, if every ``~S`` job took its ``S`` and every other ran to its time limit: the
    runner's own rules (``--parallel`` slots in file order, ``--reserve``,
    ``--min-seconds``, ``~S``), replayed on those durations. Keyed by line."""
    ends: list[float] = []  # when the running jobs end
    now, out = 0.0, {}
    for job in (j for j in jobs if j.kind in TRAIN_KINDS):
        if len(ends) >= args.parallel:
            now = max(now, ends.pop(ends.index(min(ends))))
        limit = args.time_limit - now - args.reserve
        why = job.skip_reason(limit, args.min_seconds)
        if why is not None:
            out[job.line] = f"skipped ({why})"
        else:
            out[job.line] = now
            ends.append(now + (job.needs if job.needs is not None else limit))
    return out


def dry_run(jobs: list[Job], args: argparse.Namespace) -> None:
    """The commands in the order the batch would start them (training jobs with the time
    limit the first would get; later ones get what is left then), each training job with
    its start or skip under :func:`plan`."""
    limit = args.time_limit - args.reserve
    ordered = [j for j in jobs if j.kind in TRAIN_KINDS] + [
        j for j in jobs if j.kind in AFTER_KINDS
    ]
    starts = plan(jobs, args)
    for job in ordered:
        cmd = job.command(limit if job.kind in TRAIN_KINDS else None)
        needs = f"~{job.needs:.0f}s" if job.needs is not None else ""
        at = starts.get(job.line, "after training")
        when = f"at {at:.0f} s" if isinstance(at, float) else at
        command = shlex.join(["python", *cmd[1:]])
        print(f"line {job.line:3d} {job.kind:8s} {needs:>7s}  {when}:  {command}")


def main(argv=None) -> int:
    p = parser()
    args = p.parse_args(argv)
    if args.parallel is None:
        args.parallel = len(args.gpus) if args.gpus else 1
    if args.gpus and args.parallel > len(args.gpus):
        p.error(f"--parallel {args.parallel} is more than the {len(args.gpus)} card(s) of --gpus")
    if args.time_limit <= 0 or args.parallel < 1 or args.reserve < 0:
        p.error("--time-limit must be > 0, --parallel >= 1 and --reserve >= 0")
    try:
        jobs = parse_jobs(args.jobs.read_text())
    except (OSError, ValueError) as err:
        p.error(f"{args.jobs}: {err}")
    if args.dry_run:
        dry_run(jobs, args)
        return 0
    runner = Runner(args, jobs)
    runner.run_training()
    runner.run_after()
    if args.bundle:
        runner.record["bundle"] = {"path": str(args.bundle)}
        held = bundle(args.bundle, jobs, runner.logs, since=runner.started)
        runner.record["bundle"]["contents"] = held
    runner.record["finished"] = True
    write_record(runner.logs, runner.record)
    failed = [j for j in runner.record["jobs"] if j.get("rc") not in (0, None)]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
