"""Read every benchmark JSON, old formats included, into one shape for the report.

Files written through ``python -m benchmarks run`` carry ``suite`` and ``harness``; older
files carry ``suite`` (added when they were renamed) and one of three layouts: ``environment``
+ ``rows`` (training, compile), ``environment`` + ``results`` (envs, scaling) or ``meta`` +
``rows`` (MJX envs, whose ``meta`` has no timestamp: its ``date`` is the day the file was
committed). :func:`load` gives a :class:`Result` whatever the layout.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

_VERSION_KEYS = (("jax", "jax"), ("mujoco-mjx", "mjx"), ("brax", "brax"))
_VERSION_KEYS += (("stable-baselines3", "SB3"), ("torch", "torch"), ("ale-py", "ale-py"))
_NO_MJX = ("envs", "offpolicy", "offpolicy-xla", "compile", "scaling", "pong-env", "pong-train")


@dataclasses.dataclass(frozen=True)
class Result:
    """One result file: where it ran and its rows (plain dicts, as the script wrote them)."""

    file: str
    suite: str
    card: str  # "NVIDIA H200", "CPU (2 cores)"
    date: str  # YYYY-MM-DD
    versions: str  # "jax 0.11.2, mjx 3.17.0, brax 0.14.2"
    rows: list[dict[str, Any]]
    record: dict[str, Any]  # the whole file
    quick: bool = False

    @property
    def gpu(self) -> bool:
        return not self.card.startswith("CPU")

    @property
    def conditions(self) -> str | None:
        return self.record.get("conditions") or self.record.get("meta", {}).get("conditions")


def _environment(record: dict) -> dict:
    """Device / versions / date in the ``environment_record`` layout, whatever the file."""
    if "harness" in record:  # the harness's record; versions only the script saw (a peer's) added
        env = record["harness"]["environment"]
        own = record.get("environment", {}).get("versions", {})
        extra = {k: v for k, v in own.items() if v and not env.get("versions", {}).get(k)}
        return env | {"versions": env.get("versions", {}) | extra} if extra else env
    if "environment" in record:
        return record["environment"]
    meta = record.get("meta", {})
    versions = {"jax": meta.get("jax"), "mujoco-mjx": meta.get("mujoco_mjx")}
    versions["brax"] = meta.get("brax")
    return {"device_kind": meta.get("device", "?"), "versions": versions,
            "utc": meta.get("date", "?"), "cpu_count": None}  # fmt: skip


def card_name(env: dict) -> str:
    kind = env.get("device_kind", "?")
    if kind.lower() != "cpu":
        return kind
    cores = env.get("cpu_count")
    return f"CPU ({cores} cores)" if cores else "CPU"


def versions_text(env: dict, suite: str) -> str:
    have = env.get("versions", {})
    keep = [(k, short) for k, short in _VERSION_KEYS if have.get(k)]
    if suite in _NO_MJX:  # no MJX / brax in these
        keep = [(k, s) for k, s in keep if k not in ("mujoco-mjx", "brax")]
    if suite not in ("offpolicy", "mjx-train"):  # the SB3 peer's versions
        keep = [(k, s) for k, s in keep if k not in ("stable-baselines3", "torch")]
    if suite != "pong-env":  # the ale-py peer's version
        keep = [(k, s) for k, s in keep if k != "ale-py"]
    return ", ".join(f"{short} {have[k]}" for k, short in keep)


def _rows(suite: str, record: dict) -> list[dict]:
    if suite == "scaling":
        return [{"case": case, **r} for case, pts in record.get("results", {}).items() for r in pts]
    if suite in ("envs", "pong-env", "pong-train") and "results" in record:
        return list(record["results"])
    return list(record.get("rows", []))


def suite_of(path: Path, record: dict) -> str:
    """The suite: the file's ``suite`` key, else its name's first part."""
    if record.get("suite"):
        return record["suite"]
    head = path.stem.split("_")[0]
    return {"mjx-envs": "mjx"}.get(head, head)


def load(path: Path) -> Result:
    record = json.loads(path.read_text())
    suite = suite_of(path, record)
    env = _environment(record)
    rows = _rows(suite, record)
    return Result(
        file=path.name,
        suite=suite,
        card=card_name(env),
        date=str(env.get("utc", "?"))[:10],
        versions=versions_text(env, suite),
        rows=rows,
        record=record,
        quick=bool(record.get("harness", {}).get("quick")),
    )


def load_all(folder: Path) -> list[Result]:
    """Every ``*.json`` in ``folder`` (quick runs left out), by suite, date, card, file."""
    results = [load(p) for p in sorted(folder.glob("*.json"))]
    results = [r for r in results if not r.quick]
    return sorted(results, key=lambda r: (r.suite, r.date, r.card, r.file))
