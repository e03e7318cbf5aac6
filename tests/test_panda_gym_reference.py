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
    table = format_ratios([row], runs)
    assert "| vt_gym/LiftGlass-v0 | off | scripted |" in table and f"{row.ratio_to_panda_gym:.2f}" in table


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
