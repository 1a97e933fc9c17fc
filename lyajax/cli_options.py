"""Command-line options and checks that several ``lyajax`` sub-commands share.

``eval`` and ``certify`` both read a trained run directory and write their results under
one folder of it (``RUN_DIR/eval/``, ``RUN_DIR/certify/``): the same run selection, the
same output naming and the same refusal to overwrite. ``train`` and ``eval`` both take
repeatable ``FIELD=VALUE`` items.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_repeated(parser: Any, flag: str, metavar: str, help: str) -> None:
    """A repeatable option gathering its items in a list (default: empty)."""
    parser.add_argument(flag, action="append", default=[], metavar=metavar, help=help)


def run_reader(sub: Any, name: str, help: str, doc: str, verb: str, episodes: int) -> Any:
    """The parser of a sub-command that reads a trained run (``sub``: the sub-parsers;
    ``doc``: the command module's docstring, whose first line describes it), with
    ``RUN_DIR``, ``--episodes``, ``--seeds``, ``--checkpoint`` and ``--stochastic``."""
    parser = sub.add_parser(name, help=help, description=doc.splitlines()[0])
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a directory written by lyajax train")
    parser.add_argument(
        "--episodes", type=int, default=episodes, help=f"episodes per seed (default {episodes})"
    )
    parser.add_argument("--seeds", help=f"{verb} only these of the run's seeds (e.g. 0-4)")
    parser.add_argument(
        "--checkpoint",
        action="store_true",
        help="use the latest checkpoint.npz instead of the final params.npz",
    )
    parser.add_argument("--stochastic", action="store_true", help="sample actions (default: mean)")
    return parser


def add_output(parser: Any, folder: str, default: str | None, name_help: str) -> None:
    """``--eval-seed``, ``--name`` (the output stem under ``RUN_DIR/<folder>/``), ``--force``."""
    parser.add_argument("--eval-seed", type=int, default=0, help="seed of the episode keys")
    parser.add_argument(
        "--name", default=default, help=f"output name under RUN_DIR/{folder}/ ({name_help})"
    )
    parser.add_argument(
        "--force", action="store_true", help=f"overwrite {folder}/<name>.* if present"
    )


def output_dir(args: argparse.Namespace, folder: str, name: str) -> Path:
    """``RUN_DIR/<folder>``, unless ``<name>.json`` is there already and ``--force`` is off.

    Raises:
        ValueError: the output exists (choose another ``--name`` or use ``--force``).
    """
    out_dir = Path(args.run_dir) / folder
    if (out_dir / f"{name}.json").exists() and not args.force:
        raise ValueError(f"{out_dir / name}.json exists; choose another --name or use --force")
    return out_dir
