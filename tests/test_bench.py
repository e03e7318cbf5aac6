"""``vt-gym bench env``: a real scripted episode is timed, repeated runs report their median and spread."""

import pytest

from vt_gym.bench import bench_env_repeated, format_env_bench


def test_repeated_env_bench_reports_the_median_run_and_the_spread():
    row = bench_env_repeated("vt_gym/LiftGlass-v0", tactile=False, seconds=0.2, repeat=3)
    assert row.runs == 3
    assert 0.0 < row.real_time_factor_min <= row.real_time_factor <= row.real_time_factor_max
    assert row.simulated_s == pytest.approx(0.2, abs=1.0 / 60.0)
    table = format_env_bench([row])
    assert "vt_gym/LiftGlass-v0 | off" in table and "(3 runs)" in table


def test_repeat_must_be_positive():
    with pytest.raises(ValueError, match="repeat must be a positive number of runs"):
        bench_env_repeated("vt_gym/LiftGlass-v0", tactile=False, seconds=0.1, repeat=0)
