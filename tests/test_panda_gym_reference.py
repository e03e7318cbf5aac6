"""``vt-gym bench env --panda-gym PYTHON``: the speed ratio to panda-gym's pick-and-place, measured in one run."""

from __future__ import annotations

import sys

import pytest

from vt_gym.bench import bench_env_repeated
from vt_gym.bench.panda_gym_reference import add_ratios, bench_panda_gym, format_ratios, reference_steps_per_s


def test_the_reference_speed_is_total_steps_over_total_env_time_of_its_runs():
    runs = [{"steps": 100, "step_s": 0.2, "reset_s": 0.05, "control_steps_per_s": 400.0},
            {"steps": 300, "step_s": 0.5, "reset_s": 0.25, "control_steps_per_s": 400.0}]
    assert reference_steps_per_s(runs) == pytest.approx(400.0 / 1.0)


def test_rows_get_their_ratio_to_the_reference_and_a_table():
    row = bench_env_repeated("vt_gym/LiftGlass-v0", tactile=False, seconds=0.1, policy="scripted")
    runs = [{"steps": 50, "step_s": 0.1, "reset_s": 0.0, "control_steps_per_s": 500.0}]
    add_ratios([row], runs)
    assert row.ratio_to_panda_gym == pytest.approx(row.control_steps_per_s / 500.0)
    assert row.panda_gym_steps_per_s == pytest.approx(500.0)
    table = format_ratios([row], runs)
    assert "| vt_gym/LiftGlass-v0 | off | scripted |" in table and f"| 500 | {row.ratio_to_panda_gym:.2f} |" in table


def test_each_tasks_ratio_is_to_the_reference_runs_around_it(monkeypatch, capsys, tmp_path):
    """``--panda-gym`` times the reference before, between and after the tasks; a task's rows are compared with the
    two runs around it, so a VM that drifts during the bench weighs on the row and its reference alike."""
    import json

    from vt_gym.bench import panda_gym_reference
    from vt_gym.cli import main

    speeds = iter([400.0, 500.0, 800.0])

    def fake_reference(python: str, **_: object) -> dict:  # the interpreter is not run: its speeds are given
        rate = next(speeds)
        return {"steps": 100, "step_s": 100 / rate, "reset_s": 0.0, "resets": 0, "control_steps_per_s": rate}

    monkeypatch.setattr(panda_gym_reference, "bench_panda_gym", fake_reference)
    out = tmp_path / "env.json"
    assert main(["bench", "env", "--tasks", "LiftGlass", "LiftEgg", "--seconds", "0.1", "--tactile", "off",
                 "--policy", "scripted", "--panda-gym", "python", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert [r["control_steps_per_s"] for r in record["workload"]["panda_gym_reference"]] == [400.0, 500.0, 800.0]
    glass, egg = record["rows"]
    assert glass["panda_gym_steps_per_s"] == pytest.approx(200 / (100 / 400 + 100 / 500))
    assert egg["panda_gym_steps_per_s"] == pytest.approx(200 / (100 / 500 + 100 / 800))
    for row in (glass, egg):
        assert row["ratio_to_panda_gym"] == pytest.approx(row["control_steps_per_s"] / row["panda_gym_steps_per_s"])
    assert "runs before, between and after the tasks" in capsys.readouterr().out


def test_an_interpreter_without_panda_gym_is_a_clear_error():
    # this interpreter has no panda-gym (it is not a dependency of vt-gym)
    try:
        import panda_gym  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("panda-gym is installed here")
    with pytest.raises(RuntimeError, match="panda-gym"):
        bench_panda_gym(sys.executable, steps=1)
    with pytest.raises(ValueError, match="steps"):
        bench_panda_gym(sys.executable, steps=0)
