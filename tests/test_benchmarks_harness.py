"""``python -m benchmarks``: report regenerated from the committed results, quick CPU runs."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmarks import harness, report, suites, tables
from benchmarks.adapters import Result, load_all

RESULTS = load_all(report.RESULTS_DIR)


def _section(markdown: str, suite: str) -> str:
    start = markdown.index(f"## {suite}: ")
    stop = markdown.find("\n## ", start + 1)
    return markdown[start : stop if stop > 0 else None]


def test_committed_results_md_is_the_fresh_report():
    # a diff after `python -m benchmarks report` on a clean checkout is empty
    assert report.RESULTS_MD.read_text() == report.results_markdown()
    assert report.write(report.RESULTS_DIR, report.RESULTS_MD, report.README, check=True) == []
    embedded = re.findall(r"\]\((plots/[a-z-]+\.svg)\)", report.RESULTS_MD.read_text())
    assert embedded, "a throughput plot per suite with results"
    for rel in embedded:  # the plots are committed and regenerate byte for byte (checked above)
        assert (report.RESULTS_MD.parent / rel).read_text().startswith("<?xml")


def test_readme_headline_block_is_generated_and_alone():
    text = report.README.read_text()
    assert text.count(report.BEGIN) == 1 and text.count(report.END) == 1
    block = text[text.index(report.BEGIN) + len(report.BEGIN) : text.index(report.END)]
    assert block.strip() == report.headline(RESULTS).strip()
    assert "session" not in block.lower() and "Thesis Table 5-4" not in block


def test_every_result_file_is_read_with_card_date_and_versions():
    files = sorted(p.name for p in report.RESULTS_DIR.glob("*.json"))
    assert sorted(r.file for r in RESULTS) == files
    for r in RESULTS:
        assert r.suite in suites.SUITES, r.file
        assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", r.date), (r.file, r.date)
        assert r.card and r.card != "?" and r.versions.startswith("jax "), r.file
        assert r.rows, r.file


def test_tables_have_their_columns_and_every_row_names_card_date_file():
    md = report.results_markdown()
    heads = {
        "envs": ["| env |", "envs (steps/s)", "compile s"],
        "mjx": [
            "ours / raw",
            "brax code, our model",
            "ours / brax code",
            "ours / brax robot",
            "raw baseline",
            "| file |",
        ],
        "offpolicy": ["seed-steps/s", "x SB3", "wall / one seed"],
        "onpolicy": ["vs brax", "wall / one seed", "compile s"],
        "compile": ["lower s", "XLA compile s"],
    }
    for suite, columns in heads.items():
        section = _section(md, suite)
        for col in columns:
            assert col in section, (suite, col)
    for res in RESULTS:  # each file's rows: its card and date in the table rows that cite it
        if res.suite == "envs":
            assert f"**{res.card}, {res.date}** (`{res.file}`" in md
            continue
        cited = [line for line in md.splitlines() if f"| `{res.file}` |" in line]
        assert len(cited) == len(res.rows), res.file
        assert all(line.startswith(f"| {res.card} | {res.date} |") for line in cited), res.file


def test_ratios_are_computed_from_the_peer_of_the_same_file():
    off = next(r for r in RESULTS if r.suite == "offpolicy" and r.gpu)
    sb3 = next(x for x in off.rows if x["impl"] == "sb3")["env_steps_per_s"]
    md = tables.offpolicy_table([off])
    for row in off.rows:
        if row["impl"] == "lyajax":
            # the script's own stored ratio agrees with the one the report computes
            assert row["vs_sb3_env_steps"] == pytest.approx(row["env_steps_per_s"] / sb3)
            assert f"| {tables.ratio(row['env_steps_per_s'], sb3)} |" in md
    same = [
        (res, r)
        for res in RESULTS
        if res.suite == "mjx"
        for r in res.rows
        if r.get("brax_samerobot_env_steps_per_s")
    ]
    assert same
    for _, r in same:
        assert r["ours_vs_brax_samerobot"] == pytest.approx(
            r["env_steps_per_s"] / r["brax_samerobot_env_steps_per_s"]
        )
    assert tables.ratio(3.0, 2.0) == "1.50" and tables.ratio(None, 2.0) == "–"
    assert tables.ratio(250.0, 2.0) == "125" and tables.ratio(1.0, 0) == "–"


def test_static_prose_holds_no_numbers():
    # every number in RESULTS.md comes from a JSON file: the generator's own text has none
    texts = {"intro": report.INTRO, **report.PROSE}
    texts |= {f"{n} description": s.description for n, s in suites.SUITES.items()}
    for name, text in texts.items():  # digits inside names (SB3, mjx) are no numbers
        assert not re.search(r"(?<![A-Za-z])\d", text), name
    md = report.results_markdown()
    assert "session" not in md.lower() and "issue" not in md.lower()


def test_report_reads_a_harness_file_and_leaves_quick_runs_out(tmp_path):
    folder = tmp_path / "results"
    shutil.copytree(report.RESULTS_DIR, folder)
    env = {"device_kind": "NVIDIA H100 80GB HBM3", "utc": "2026-12-20T10:00:00+00:00",
           "cpu_count": 16, "versions": {"jax": "0.11.2"}}  # fmt: skip
    row = {"env": "car", "batch": 8, "env_steps_per_s": 1234.5, "compile_s": 1.0}
    rec = {"suite": "envs", "config": {"steps": 5, "repeats": 1}, "results": [row]}
    path = folder / "envs_nvidia_h100_80gb_hbm3_2026-12-20.json"
    path.write_text(json.dumps(rec | {"harness": {"quick": False, "environment": env}}))
    (folder / "envs_cpu_2026-12-20.json").write_text(
        json.dumps(rec | {"harness": {"quick": True, "environment": env | {"utc": "2026-12-21"}}})
    )
    killed = folder / "envs_cpu_2026-12-22.json"  # a run killed before its first row
    killed.write_text(json.dumps({"suite": "envs", "rows": [], "harness": {"quick": False,
                                  "environment": env | {"utc": "2026-12-22"}}}))  # fmt: skip
    md = report.results_markdown(folder)
    assert f"(`{killed.name}`): no row finished" in md
    assert f"**NVIDIA H100 80GB HBM3, 2026-12-20** (`{path.name}`" in md
    assert "1.23 k" in _section(md, "envs") and "2026-12-21" not in md


def test_gpu_commands_fit_the_device_budget():
    lines = harness.gpu_commands()
    for suite in suites.SUITES.values():
        calls = [ln for ln in lines if ln.endswith(f"benchmarks run {suite.name} --out $OUT")]
        assert len(calls) == (1 if suite.built else 0), suite.name
        assert sum(s.timeout_s for s in suite.steps) <= suites.DEVICE_BUDGET_S - 30
        assert all(len(c) <= 2000 for c in calls)


def test_unknown_and_unbuilt_suites_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown suite 'nope'"):
        suites.get("nope")
    unbuilt = suites.Suite(name="later", description="not measured by any script", built=False)
    with pytest.raises(SystemExit, match="not built"):
        harness.run_suite(unbuilt, tmp_path)
    assert not list(tmp_path.iterdir())
    assert all(s.built and s.steps for s in suites.SUITES.values())


_PONG_JAX = {"impl": "jax:pong-safe", "device": "NVIDIA H100 80GB HBM3", "batch": 1024,
             "env_steps_per_s": 4000.0, "frames_per_s": 16000.0, "compile_s": 9.0}  # fmt: skip
_PONG_ALE = _PONG_JAX | {"impl": "ale_py.AtariVectorEnv", "device": "cpu x 16 threads",
                         "batch": 64, "env_steps_per_s": 2000.0, "compile_s": None}  # fmt: skip
_PONG_TRAIN = {"impl": "lyajax", "algo": "lppo", "env": "pong-safe", "device": "gpu", "seeds": 1,
               "envs": 64, "unroll": 128, "env_steps_per_call": 81920, "compile_s": 30.0,
               "call_s_median": 4.0, "env_steps_per_s": 20480.0}  # fmt: skip


def test_pong_suites_build_their_argv_and_the_scripts_take_it(tmp_path, monkeypatch):
    from benchmarks import pong_env, pong_train

    env_suite, train_suite = suites.get("pong-env"), suites.get("pong-train")
    assert "ale-py" in env_suite.peer and train_suite.heavy_quick and not env_suite.heavy_quick
    path = tmp_path / "x.json"
    (env_step,), (train_step,) = env_suite.steps, train_suite.steps
    quick = harness.step_command(env_step, path, quick=True, gpu_lock=None, python="py")
    assert quick[:3] == ["py", "-m", "benchmarks.pong_env"] and quick[-2:] == ["--out", str(path)]
    full = harness.step_command(env_step, path, quick=False, gpu_lock="lock", python="py")
    assert "1,1024,8192" in full and "--gpu-lock" not in full  # the script takes none
    cmd = harness.step_command(train_step, path, quick=True, gpu_lock=None, python="py")
    assert cmd[2] == "benchmarks.pong_train" and "ppo,lppo" not in cmd
    full = harness.step_command(train_step, path, quick=False, gpu_lock=None, python="py")
    assert "ppo,lppo" in full and "8,64,256" in full
    # each script's main takes both argument sets; the timed cells are faked (no compile)
    cells = []
    monkeypatch.setattr(pong_env, "bench_jax", lambda *a: cells.append(a) or dict(_PONG_JAX))
    monkeypatch.setattr(pong_env, "bench_ale", lambda *a: cells.append(a) or dict(_PONG_ALE))
    monkeypatch.setattr(pong_train, "bench", lambda *a: cells.append(a) or dict(_PONG_TRAIN))
    for module, step in ((pong_env, env_step), (pong_train, train_step)):
        for args in (step.args, step.quick):
            cells.clear()
            record = module.main([*args, "--out", str(tmp_path / "cells.json")])
            assert record["results"] and cells
    assert [c[:3] for c in cells] == [("ppo", "pong-safe", 2)]  # quick pong_train: two envs


def test_pong_result_files_render_with_the_peer_ratio(tmp_path):
    env = {"device_kind": "NVIDIA H100 80GB HBM3", "utc": "2026-12-20T10:00:00+00:00",
           "cpu_count": 16, "versions": {"jax": "0.11.2"}}  # fmt: skip
    for name, rows in (("pong-env", [_PONG_JAX, _PONG_ALE]), ("pong-train", [_PONG_TRAIN])):
        rec = {"suite": name, "environment": {"versions": {"ale-py": "0.12.1"}},
               "results": rows, "harness": {"quick": False, "environment": env}}  # fmt: skip
        (tmp_path / f"{name}_nvidia_h100_80gb_hbm3_2026-12-20.json").write_text(json.dumps(rec))
    md = report.results_markdown(tmp_path)
    section = _section(md, "pong-env")
    assert "| jax:pong-safe | NVIDIA H100 80GB HBM3 | 1024 | 4 k |" in section
    assert "| 2.00 |" in section and "| peer |" in section and "ale-py 0.12.1" in section
    assert "| lppo | pong-safe | 1 | 64 | 128 |" in _section(md, "pong-train")
    assert "ale-py" not in _section(md, "pong-train")


def _run_quick(names: list[str], out) -> list[dict]:
    cmd = [sys.executable, "-m", "benchmarks", "run", *names, "--quick", "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    records = [json.loads(p.read_text()) for p in sorted(out.glob("*.json"))]
    assert sorted(r["suite"] for r in records) == sorted(names)
    for rec in records:
        h = rec["harness"]
        assert h["quick"] is True and h["environment"]["device_kind"]
        assert (
            h["environment"]["versions"]["jax"]
            and "JAX_DEFAULT_MATMUL_PRECISION" in h["environment"]
        )
        assert all(s.get("rc") == 0 for s in h["steps"] if "argv" in s), h["steps"]
    return records


@pytest.mark.heavy  # ~110 s of XLA compiles on the 2-core CI box; the report is also
# checked on stored and synthetic records by the tests above
def test_quick_run_of_the_cheap_suites_on_cpu(tmp_path):
    records = _run_quick(["envs", "compile", "mjx-train"], tmp_path)
    by = {r["suite"]: r for r in records}
    (train,) = by["mjx-train"]["rows"]  # `lyajax train` as a user runs it, small SAC
    assert train["impl"] == "lyajax" and train["env_steps_per_s"] > 0 and train["compile_s"] > 0
    assert {(x["env"], x["batch"]) for x in by["envs"]["results"]} == {
        ("cartpole-cost", 1),
        ("cartpole-cost", 8),
    }
    assert by["compile"]["rows"][0]["compile_s"] > 0
    for p in tmp_path.glob("*.json"):  # named by suite, card and date
        assert re.fullmatch(r"(envs|compile|mjx-train)_cpu_\d{4}-\d{2}-\d{2}\.json", p.name)
        rec = json.loads(p.read_text())
        rec["harness"]["quick"] = False  # as a full run: the report renders it
        p.write_text(json.dumps(rec))
    md = report.results_markdown(tmp_path)
    assert "| cartpole-cost |" in _section(md, "envs") and "| point-circle |" in md
    assert "| lyajax | sac | cartpole-cost | 2 | 1000 |" in _section(md, "mjx-train")


@pytest.mark.heavy
@pytest.mark.parametrize(
    "name",
    [
        "offpolicy",
        "offpolicy-xla",
        "onpolicy",
        "scaling",
        "mjx",
        "mjx-stability",
        "pong-env",
        "pong-train",
    ],  # fmt: skip
)
def test_quick_run_of_the_heavier_suites(tmp_path, name):
    (rec,) = _run_quick([name], tmp_path)
    assert rec.get("rows") or rec.get("results")


def test_a_step_at_its_limit_is_killed_with_its_children(tmp_path):
    pid_file = tmp_path / "child.pid"
    code = (
        "import subprocess, sys; p = subprocess.Popen(['sleep', '60']); "
        f"open({str(pid_file)!r}, 'w').write(str(p.pid)); p.wait()"
    )
    assert harness._run_step([sys.executable, "-c", code], 3) == "killed at its 3 s limit"
    stat = Path(f"/proc/{int(pid_file.read_text())}/stat")
    for _ in range(50):  # the grandchild went with the step (gone, or a zombie left unreaped)
        if not stat.exists() or stat.read_text().split(") ")[-1].startswith("Z"):
            break
        time.sleep(0.1)
    else:
        raise AssertionError("the step's child outlived it")
    assert harness._run_step([sys.executable, "-c", "pass"], 30) == 0


def test_mjx_train_headline_divides_by_the_same_family_of_the_same_file():
    from benchmarks import headline
    from benchmarks.adapters import Result

    rows = [
        {"impl": "lyajax", "algo": "lppo", "env": "ant-safe", "seeds": 10, "env_steps_per_s": 3e3},
        {"impl": "lyajax", "algo": "lsac", "env": "ant-safe", "seeds": 10, "env_steps_per_s": 1e3},
        {"impl": "lyajax", "algo": "sac", "env": "ant-safe", "seeds": 10, "failed": ["boom"]},
        {"impl": "sb3", "algo": "ppo", "env": "HalfCheetah-v5", "env_steps_per_s": 1.5e3},
        {"impl": "sb3", "algo": "sac", "env": "HalfCheetah-v5", "env_steps_per_s": 50.0},
    ]
    res = Result("f.json", "mjx-train", "NVIDIA H100", "2026-12-17", "jax 0.11.2", rows, {})
    text = headline.mjx_train_sentence([res])
    assert "LPPO on `ant-safe` 3 k seed-steps/s with 10 seeds (2.0x SB3 PPO)" in text
    assert "LSAC on `ant-safe` 1 k seed-steps/s with 10 seeds (20.0x SB3 SAC)" in text
    assert "SAC on" not in text.replace("LSAC on", "")  # the failed row is left out
    assert text.endswith(
        "(2.0x SB3 PPO), LSAC on `ant-safe` 1 k seed-steps/s with 10 seeds "
        "(20.0x SB3 SAC) (NVIDIA H100, 2026-12-17)"
    )
    no_peer = Result("g.json", "mjx-train", "NVIDIA H100", "2026-12-17", "jax", rows[:2], {})
    assert headline.mjx_train_sentence([no_peer]) is None


def test_environment_record_names_the_xla_flags(monkeypatch):
    # a compile or speed number depends on them (e.g. GPU autotuning), so the file says which
    from benchmarks import common

    monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_autotune_level=0")
    assert common.environment_record()["XLA_FLAGS"] == "--xla_gpu_autotune_level=0"
    monkeypatch.delenv("XLA_FLAGS")
    assert common.environment_record()["XLA_FLAGS"] is None


def test_xla_rows_are_divided_by_the_first_default_row_of_their_file():
    from envs_jax import xla_cpu

    cpu = f" {xla_cpu.FLAG}"  # what importing envs_jax adds in every process: not a setting
    rows = [
        {"algo": "lac", "seeds": 10, "xla_flags": cpu.strip(), "grad_steps_per_s": 100.0},
        {"algo": "lac", "seeds": 10, "xla_flags": "--xla_gpu_x=" + cpu, "grad_steps_per_s": 150.0},
        {"algo": "lac", "seeds": 10, "xla_flags": None, "grad_steps_per_s": 110.0},
    ]
    res = Result("x.json", "offpolicy-xla", "NVIDIA H200", "2026-12-25", "jax", rows, {})
    lines = [ln for ln in tables.offpolicy_xla_table([res]).splitlines() if "x.json" in ln]
    assert [ln.split(" | ")[4] for ln in lines] == ["(default)", "`--xla_gpu_x=`", "(default)"]
    assert [ln.split(" | ")[-2] for ln in lines] == ["1.00", "1.50", "1.10"]


def test_a_steps_environment_reaches_its_process(tmp_path):
    out = tmp_path / "flags.txt"
    code = f"import os; open({str(out)!r}, 'w').write(os.environ['XLA_FLAGS'])"
    assert harness._run_step([sys.executable, "-c", code], 60, {"XLA_FLAGS": "--a=1"}) == 0
    assert out.read_text() == "--a=1"
    (suite,) = [s for s in suites.SUITES.values() if s.name == "offpolicy-xla"]
    flags = [dict(step.env).get("XLA_FLAGS", "") for step in suite.steps]
    assert flags[0] == flags[-1] == "" and len(set(flags)) == len(flags) - 1
