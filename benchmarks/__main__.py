"""``python -m benchmarks {run,report,gpu,list}``: the one entry point of the benchmarks.

python -m benchmarks list                          # the suites and their peers
python -m benchmarks run envs offpolicy [--quick] [--out DIR] [--gpu-lock FILE]
python -m benchmarks report [--results DIR]        # RESULTS.md + README headline block
python -m benchmarks gpu                           # one device command per suite
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from benchmarks import harness, report, suites


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run suites; one JSON per suite in --out")
    run.add_argument("suites", nargs="+", metavar="SUITE", help=", ".join(suites.SUITES))
    run.add_argument("--quick", action="store_true", help="CPU smoke sizes (not for RESULTS.md)")
    run.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder of the JSON files (default: benchmarks/results, or a temp folder with "
        "--quick)",
    )
    run.add_argument("--gpu-lock", default=None, help="lock file shared by benchmark processes")
    rep = sub.add_parser("report", help="regenerate RESULTS.md and the README headline block")
    rep.add_argument("--results", type=Path, default=report.RESULTS_DIR)
    rep.add_argument("--markdown", type=Path, default=report.RESULTS_MD)
    rep.add_argument("--readme", type=Path, default=report.README)
    rep.add_argument("--check", action="store_true", help="only exit 1 if a file would change")
    sub.add_parser("gpu", help="print one device command per suite (each fits 10 minutes)")
    sub.add_parser("list", help="the suites")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "run":
        try:
            chosen = [suites.get(name) for name in args.suites]
        except ValueError as e:
            raise SystemExit(str(e)) from None
        default = Path(tempfile.gettempdir()) / "benchmarks-quick" if args.quick else None
        out = args.out or default or report.RESULTS_DIR
        for suite in chosen:
            harness.run_suite(suite, out, quick=args.quick, gpu_lock=args.gpu_lock)
    elif args.command == "report":
        changed = report.write(args.results, args.markdown, args.readme, check=args.check)
        for path in changed:
            print(f"{'would change' if args.check else 'wrote'} {path}")
        return 1 if args.check and changed else 0
    elif args.command == "gpu":
        print("\n".join(harness.gpu_commands()))
    else:
        for s in suites.SUITES.values():
            state = "" if s.built else " [not built]"
            print(f"{s.name:14s} {s.description}{state}" + (f" (peer: {s.peer})" if s.peer else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
