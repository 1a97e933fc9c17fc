"""Quickstart (the README's ``make run``): LAC vs SAC on ``cartpole-cost``, a few seeds.

A shortened version of thesis Fig. 5-9 (§5-6-1, CartPole MDP task): LAC with the value
Lyapunov function (alpha3 = 1.0 and H_t = -1 for CartPole, Table 5-3, as set by
``lyajax.agents.lac.default_config``) against cost-minimising SAC, both with the thesis
defaults of their agent modules (nothing tuned here), trained for ``--steps`` env steps
per seed instead of the thesis's 6e5 so that it finishes in a few minutes on a 2-core
CPU. The loop settings that are shortened (all visible in each run's ``config.json``):

- ``total_steps`` 10 000 per seed (thesis: 6e5); both reach the full 250-step episode
  well before that on CartPole;
- ``grad_steps_per_iter`` 20 gradient steps per 100 env steps (code: 50, notes §1.0);
- ``eval_every`` 1 000 env steps, ``eval_episodes`` 5 (code: 2048 and 10);
- ``warmup_steps`` 1 000 random-action steps (code's ``min_memory_size``).

Writes ``runs/quickstart/{lac,sac}/`` (run directories, see README "Run directories") and the
overlay ``runs/quickstart/lac_vs_sac.png`` (mean ± 1 sd of ``eval/cost`` over seeds).
Re-running is idempotent: a finished run is kept and only re-plotted, an interrupted one
is resumed from its checkpoint; ``--force`` retrains from scratch.

Usage::

    python -m experiments.quickstart [--out runs/quickstart] [--seeds 0-2] [--steps 10000]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lyajax import cli, plotting, runs

ALGOS = ("lac", "sac")
ENV = "cartpole-cost"
LOOP = ("eval_every=1000", "eval_episodes=5", "warmup_steps=1000", "grad_steps_per_iter=20")


def train_one(algo: str, out: Path, seeds: str, steps: int, force: bool) -> int:
    """Train (or resume, or keep) ``out/algo``; returns the CLI exit status."""
    run_dir = out / algo
    if not force and (run_dir / runs.PARAMS).exists():
        print(f"{run_dir}: finished run kept (use --force to retrain)")
        return 0
    common = ["--no-progress"] if not sys.stderr.isatty() else []
    if not force and (run_dir / runs.CHECKPOINT).exists():
        return cli.main(["train", "--resume", str(run_dir)] + common)
    argv = ["train", "--algo", algo, "--env", ENV, "--seeds", seeds, "--steps", str(steps)]
    argv += ["--out", str(run_dir), "--checkpoint-secs", "30"] + common
    for item in LOOP:
        argv += ["--set", item]
    if force:
        argv.append("--force")
    return cli.main(argv)


def summary(out: Path) -> str:
    """Final ``eval/cost`` mean ± sd over seeds per algorithm, as Markdown rows."""
    lines = ["| algo | env steps | final eval/cost (mean ± sd) | final eval/length |",
             "|---|---|---|---|"]  # fmt: skip
    for algo in ALGOS:
        table = runs.read_metrics(out / algo / runs.METRICS)
        steps, cost, cost_sd = plotting.mean_sd(table, "eval/cost")
        _, length, _ = plotting.mean_sd(table, "eval/length")
        lines.append(
            f"| {algo} | {int(steps[-1])} | {cost[-1]:.3g} ± {cost_sd[-1]:.2g} | {length[-1]:.0f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and write the overlay plot; returns the exit status."""
    p = argparse.ArgumentParser(prog="python -m experiments.quickstart", description=__doc__)
    p.add_argument("--out", default="runs/quickstart", help="output folder")
    p.add_argument("--seeds", default="0-2", help="seeds (default 0-2)")
    p.add_argument("--steps", type=int, default=10_000, help="env steps per seed")
    p.add_argument("--force", action="store_true", help="retrain even if runs exist")
    args = p.parse_args(argv)
    out = Path(args.out)
    for algo in ALGOS:
        rc = train_one(algo, out, args.seeds, args.steps, args.force)
        if rc:
            return rc
    png = plotting.plot_runs([out / a for a in ALGOS], out / "lac_vs_sac.png", metric="eval/cost")
    print(summary(out))
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
