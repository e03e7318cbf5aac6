"""The documentation builds and its tables are what the committed data gives.

Every results and speed table in README.md and docs/ sits in a generated block (``<!-- generated: NAME -->``) that
``vt-gym docs`` writes from baselines/ and benchmarks/; a table edited by hand, or data changed without
regenerating the docs, fails here.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vt_gym.reporting.blocks import GENERATORS, blocks, check, doc_files, render
from vt_gym.reporting.fidelity import fidelity

ROOT = Path(__file__).resolve().parents[1]


def test_every_generated_block_equals_what_its_data_gives_now():
    diffs = check(ROOT)
    assert not diffs, "run `vt-gym docs` to regenerate:\n" + "\n".join(
        f"{d.path}: {d.name}: {d.reason}" for d in diffs)


def test_the_docs_carry_generated_tables_and_name_only_known_generators():
    names = [name for path in doc_files(ROOT) for name, _ in blocks(path.read_text())]
    assert {"table1", "table1-fidelity", "detection", "learned", "speed-env"} <= set(names)
    assert set(names) <= set(GENERATORS)


def test_fidelity_figures_against_the_paper_are_computed_from_table1():
    f = fidelity(ROOT / "baselines/results/table1_sim.csv", ROOT / "baselines/table1_paper.csv")
    assert f.n == 7
    assert round(f.slips_spearman, 2) == 0.96
    assert len(f.durations_within) == 6
    assert len(f.compressions_within) == 3
    assert "0.96" in render(ROOT, "table1-fidelity")


def test_every_speed_file_records_its_machine_workload_and_date():
    for path in sorted((ROOT / "benchmarks").glob("*.json")):
        record = json.loads(path.read_text())
        for key in ("machine", "workload", "command", "date_utc", "rows", "load_average_at_start"):
            assert record.get(key) is not None, (path.name, key)
        assert record["machine"]["cpu_model"] and record["machine"]["cores"]


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None,
                    reason="mkdocs is not installed (the dev extra: pip install -e '.[dev]')")
def test_the_site_builds_strictly(tmp_path):
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                            cwd=ROOT, capture_output=True, text=True, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_bunch_time_step_table_counts_each_step_and_names_the_seeds_whose_outcome_moved(tmp_path):
    from vt_gym.reporting.results_tables import BUNCH_SEEDS, BUNCH_SEEDS_COARSE_STEP, bunch_time_step

    fields = ("seed", "success", "unstable", "damaged", "truncated", "simulated_s", "damage_cause", "duration_s")
    runs = {BUNCH_SEEDS_COARSE_STEP: [("3", "True", "False", "230.0"), ("9", "False", "True", "133.7")],
            BUNCH_SEEDS: [("3", "True", "False", "232.0"), ("9", "True", "False", "239.7")]}
    for name, rows in runs.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True)
        lines = [",".join(fields)] + [f"{s},{ok},{unstable},False,False,{t},,{t}" for s, ok, unstable, t in rows]
        path.write_text("\n".join(lines) + "\n")
        step_s = 1.0 / 720.0 if name == BUNCH_SEEDS_COARSE_STEP else 1.0 / 1440.0  # what each run's config recorded
        config = {"tasks": {"vt_gym/PickGrapeFromBunch-v0": {"physics": {"time_step_s": step_s}}}}
        path.with_name("config.json").write_text(json.dumps(config))
    table = bunch_time_step(tmp_path)
    assert "| 1/720 s | 2 | 1 | 1 | 0 | 0 | 181.8 |" in table
    assert "| 1/1440 s (default) | 2 | 2 | 0 | 0 | 0 | 235.8 |" in table
    assert "Seeds whose outcome differs: 9 (unstable at 1/720 s, every berry at 1/1440 s)." in table
