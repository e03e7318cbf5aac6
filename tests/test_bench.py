"""``vt-gym bench env``: real episodes (scripted or the baseline) are timed; repeated runs report median and spread."""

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


def test_baseline_policy_drives_the_tactile_bench():
    row = bench_env_repeated("vt_gym/LiftGlass-v0", tactile=True, seconds=0.5, policy="baseline")
    assert row.policy == "baseline" and row.tactile and row.real_time_factor > 0.0
    assert "| vt_gym/LiftGlass-v0 | on | baseline |" in format_env_bench([row])


def test_baseline_policy_needs_the_tactile_images():
    with pytest.raises(ValueError, match="policy 'baseline' needs tactile=True"):
        bench_env_repeated("vt_gym/LiftGlass-v0", tactile=False, seconds=0.1, policy="baseline")
    with pytest.raises(ValueError, match="policy must be one of"):
        bench_env_repeated("vt_gym/LiftGlass-v0", tactile=True, seconds=0.1, policy="random")


def test_cli_bench_runs_the_baseline_with_the_digits_on_and_refuses_it_off(capsys):
    from vt_gym.cli import main

    assert main(["bench", "env", "--tasks", "vt_gym/LiftGlass-v0", "--seconds", "0.3", "--tactile", "on"]) == 0
    assert "| vt_gym/LiftGlass-v0 | on | baseline |" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="--policy baseline needs --tactile on"):
        main(["bench", "env", "--tasks", "vt_gym/LiftGlass-v0", "--policy", "baseline", "--tactile", "both"])
