"""``vt-gym bench env``: real episodes (scripted or the baseline) are timed; repeated runs report median and spread."""

import numpy as np
import pytest

from vt_gym.bench import bench_env_repeated, format_env_bench


@pytest.mark.episode
def test_repeated_env_bench_reports_the_median_run_and_the_spread():
    row = bench_env_repeated("vt_gym/LiftGlass-v0", tactile=False, seconds=0.2, repeat=3, policy="scripted")
    assert row.runs == 3
    assert 0.0 < row.real_time_factor_min <= row.real_time_factor <= row.real_time_factor_max
    assert row.simulated_s == pytest.approx(0.2, abs=1.0 / 60.0)
    table = format_env_bench([row])
    assert "vt_gym/LiftGlass-v0 | off" in table and "(3 runs)" in table


def test_repeat_must_be_positive():
    with pytest.raises(ValueError, match="repeat must be a positive number of runs"):
        bench_env_repeated("vt_gym/LiftGlass-v0", tactile=False, seconds=0.1, repeat=0)


@pytest.mark.episode
def test_baseline_policy_drives_the_tactile_bench():
    row = bench_env_repeated("vt_gym/LiftGlass-v0", tactile=True, seconds=0.5, policy="baseline")
    assert row.policy == "baseline" and row.tactile and row.real_time_factor > 0.0
    assert "| vt_gym/LiftGlass-v0 | on | baseline |" in format_env_bench([row])


def test_baseline_policy_needs_the_tactile_images():
    with pytest.raises(ValueError, match="policy 'baseline' needs tactile=True"):
        bench_env_repeated("vt_gym/LiftGlass-v0", tactile=False, seconds=0.1, policy="baseline")
    with pytest.raises(ValueError, match="policy must be one of"):
        bench_env_repeated("vt_gym/LiftGlass-v0", tactile=True, seconds=0.1, policy="random")


@pytest.mark.episode
def test_cli_bench_runs_explore_and_the_baseline_by_default_and_refuses_the_baseline_blind(capsys):
    from vt_gym.cli import main

    assert main(["bench", "env", "--tasks", "vt_gym/LiftGlass-v0", "--seconds", "0.3", "--tactile", "on"]) == 0
    out = capsys.readouterr().out
    assert "| vt_gym/LiftGlass-v0 | on | explore |" in out and "| vt_gym/LiftGlass-v0 | on | baseline |" in out
    with pytest.raises(SystemExit, match="--policy baseline needs --tactile on"):
        main(["bench", "env", "--tasks", "vt_gym/LiftGlass-v0", "--policy", "baseline", "--tactile", "both"])


@pytest.mark.episode
def test_explore_workload_closes_hard_and_counts_its_resets():
    """The exploring policy crushes the glass within a few seconds: its episodes end early and the resets are timed."""
    row = bench_env_repeated("vt_gym/LiftGlass-v0", tactile=False, seconds=6.0, policy="explore")
    assert row.policy == "explore" and row.resets >= 1 and row.ms_per_reset > 0.0
    assert row.real_time_factor_with_policy <= row.real_time_factor
    assert row.step_s + row.reset_s == pytest.approx(row.steps / row.control_steps_per_s)
    assert "| vt_gym/LiftGlass-v0 | off | explore |" in format_env_bench([row])


def test_exploring_policy_is_seeded_and_closes_at_full_speed():
    from vt_gym.policies import RandomExploration

    a, b = RandomExploration(seed=3), RandomExploration(seed=3)
    actions = [a.predict(None)[0] for _ in range(50)]
    assert all((x == b.predict(None)[0]).all() for x in actions)
    assert all(x[3] == -1.0 and (abs(x[:3]) <= 0.2).all() for x in actions)
    with pytest.raises(ValueError, match="motion_scale must be in"):
        RandomExploration(motion_scale=2.0)


def test_detector_bench_times_real_updates(capsys):
    from vt_gym.cli import main

    assert main(["bench", "detector"]) == 0
    out = capsys.readouterr().out
    assert "| 320x240 | 2000 |" in out


@pytest.mark.episode
def test_vector_bench_steps_parallel_envs_and_compares_with_one():
    from vt_gym.bench.vector_bench import bench_vector, format_vector_bench

    rows = bench_vector("vt_gym/LiftGlass-v0", n_envs=2, steps=30, tactile=True, tactile_size=(64, 48),
                        warmup_steps=5)
    assert [row.kind for row in rows] == ["AsyncVectorEnv", "SubprocVecEnv", "HybridVecEnv"]
    for row in rows:
        assert row.n_envs == 2 and row.steps_per_s > 0.0 and row.single_steps_per_s > 0.0
    table = format_vector_bench(rows)
    assert "| vt_gym/LiftGlass-v0 | 64x48 | HybridVecEnv | 2 |" in table
    with pytest.raises(ValueError, match="kinds must be among"):
        bench_vector("vt_gym/LiftGlass-v0", kinds=("ThreadVecEnv",))
    with pytest.raises(ValueError, match="n_envs must be at least 2"):
        bench_vector("vt_gym/LiftGlass-v0", n_envs=1)


@pytest.mark.episode
def test_cli_bench_runs_the_baseline_only_where_it_can_see(capsys):
    from vt_gym.cli import main

    args = ["bench", "env", "--tasks", "vt_gym/LiftGlass-v0", "--seconds", "0.2", "--tactile", "both"]
    assert main([*args, "--policy", "explore", "baseline"]) == 0
    out = capsys.readouterr().out
    assert "| off | explore |" in out and "| on | baseline |" in out and "| off | baseline |" not in out
    with pytest.raises(SystemExit, match="--policy baseline needs --tactile on"):
        main([*args[:-1], "off", "--policy", "explore", "baseline"])


@pytest.mark.episode
def test_grip_trace_reports_each_pads_contact_points_and_force(capsys):
    """``python -m vt_gym.bench.grip_trace``: the smooth plug closed on for 7.5 s (its touch at about 6.2 s); the
    episode's last line has both pads in contact, with their points and their force."""
    from vt_gym.bench.grip_trace import main

    assert main(["UnplugSmoothConnector", "0", "max_episode_steps=450", "tactile_width=64", "tactile_height=48"]) == 0
    lines = capsys.readouterr().out.splitlines()
    last_pads = [line for line in lines if "left/right" in line][-1].split("left/right:")[1].split("points")
    counts = [int(part.split()[-1]) for part in last_pads[:-1]]
    forces = [float(part.split()[0]) for part in last_pads[1:]]
    assert len(counts) == 2 and min(counts) > 0 and min(forces) > 0.0
    assert lines[-1].startswith("vt_gym/UnplugSmoothConnector-v0 seed 0: 450 steps")
    assert sum("(closing ended)" in line for line in lines) == 1  # the touch stopped the closing


def test_grip_trace_refuses_an_assignment_without_a_value():
    from vt_gym.bench.grip_trace import main

    with pytest.raises(SystemExit, match="KEY=VALUE expects key=value"):
        main(["UnplugSmoothConnector", "0", "tactile_width"])


def test_tactile_bench_repeats_each_task_and_reports_every_runs_median():
    from vt_gym.bench.tactile_bench import format_worst_case, run_worst_case_bench

    (row,) = run_worst_case_bench(steps=4, env_ids=("vt_gym/LiftGlass-v0",), warmup_steps=2, repeat=2)
    assert row["runs"] == 2 and len(row["run_medians_ms"]) == 2
    assert row["frames"] % 2 == 0 and row["frames"] >= 2 * 2 * 4  # two DIGITs, every step of both runs
    assert all(m > 0.0 for m in row["run_medians_ms"])
    assert "| LiftGlass-v0 |" in format_worst_case([row])
    with pytest.raises(ValueError, match="repeat"):
        run_worst_case_bench(steps=1, env_ids=("vt_gym/LiftGlass-v0",), warmup_steps=1, repeat=0)


def test_drift_is_the_least_squares_slope_of_each_coordinate():
    from vt_gym.bench.held_drift import drift_m_s

    times = [0.0, 0.5, 1.0, 1.5]
    positions = [np.array([0.001 * t, -0.002 * t + 0.01, 0.0]) for t in times]
    assert np.allclose(drift_m_s(times, positions), [0.001, -0.002, 0.0])
    assert np.isnan(drift_m_s([0.0], positions[:1])).all()


@pytest.mark.episode
def test_held_drift_grips_detaches_holds_and_carries_the_tomato():
    """``python -m vt_gym.bench.held_drift``: the paper's controller detaches the tomato (seed 0, 13 s), then each
    phase holds the fruit and reads its drift in the hand's frame; a held fruit creeps well under a millimetre per
    second."""
    from vt_gym.bench.held_drift import format_drift, measure_drift

    result = measure_drift("vt_gym/DetachTomato-v0", 0, hold_s=0.5, carry_s=0.5)
    assert result["detached"] and 0.0 < result["pull_s"] < 60.0
    assert min(result["pad_contact_points"]) >= 1
    assert set(result["phases"]) == {"still", "carried"}
    for phase in result["phases"].values():
        assert phase["held"] and not phase["ended"] and phase["seconds"] == pytest.approx(0.5, abs=0.02)
        assert np.isfinite(phase["drift_m_s"]).all() and phase["speed_m_s"] < 1e-3
    text = format_drift(result)
    assert "detached after" in text and "still" in text and "carried" in text


@pytest.mark.slow
def test_the_stick_band_holds_the_tomato_where_pybullets_friction_lets_it_creep():
    """Issue 26's target, a held fruit's drift <= 0.02 mm/s relative to the hand, still and carried at 1 mm/s, is
    met by the pads' stick band (vt_gym.sim.fruits.stiction); PyBullet's friction alone creeps faster."""
    from vt_gym.bench.held_drift import measure_drift

    held = measure_drift("vt_gym/DetachTomato-v0", 0, hold_s=3.0, carry_s=3.0)
    creeping = measure_drift("vt_gym/DetachTomato-v0", 0, {"stick_band_m_s": 0.0}, hold_s=3.0, carry_s=3.0)
    for name in ("still", "carried"):
        assert held["phases"][name]["held"] and held["phases"][name]["speed_m_s"] <= 0.02e-3
    assert creeping["phases"]["still"]["speed_m_s"] > 0.02e-3


@pytest.mark.episode
def test_env_bench_times_a_configuration_and_takes_short_names(capsys):
    from vt_gym.cli import main

    args = ["bench", "env", "--tasks", "LiftGlass", "--seconds", "0.2", "--tactile", "off", "--policy", "scripted"]
    assert main([*args, "--env-kwarg", "gripper_command=grasp"]) == 0
    assert "| vt_gym/LiftGlass-v0 gripper_command=grasp | off | scripted |" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main([*args, "--env-kwarg", "gripper_command=clamp"])
    assert "gripper_command must be one of ['move', 'grasp'], got 'clamp'" in capsys.readouterr().err


@pytest.mark.episode
def test_env_bench_times_two_configurations_in_turn():
    from vt_gym.bench import bench_env_versus

    base, other = bench_env_versus("vt_gym/LiftGlass-v0", tactile=False, seconds=0.2, repeat=2, policy="scripted",
                                   versus_kwargs={"solver_iterations": 200})
    assert base.env_kwargs == {} and other.env_kwargs == {"solver_iterations": 200}
    assert base.runs == other.runs == 2 and base.steps == other.steps
    assert "| vt_gym/LiftGlass-v0 solver_iterations=200 | off | scripted |" in format_env_bench([base, other])


def test_a_labelled_bench_file_keeps_the_other_configurations(tmp_path):
    import json

    from vt_gym.bench.labelled import merge_labelled

    out = tmp_path / "bench.json"
    assert merge_labelled([{"label": "a", "v": 1}], "a", out) == ([{"label": "a", "v": 1}], ["a"])
    out.write_text(json.dumps({"rows": [{"label": "a", "v": 1}, {"label": "b", "v": 2}, {"label": "a", "v": 3}]}))
    rows, labels = merge_labelled([{"label": "a", "v": 9}], "a", out)
    assert rows == [{"label": "a", "v": 9}, {"label": "b", "v": 2}] and labels == ["a", "b"]
    rows, labels = merge_labelled([{"label": "c", "v": 4}], "c", out)
    assert labels == ["a", "b", "c"] and rows[-1] == {"label": "c", "v": 4} and len(rows) == 4


def test_the_drift_table_has_a_row_per_configuration_and_fruit():
    from vt_gym.reporting.drift_tables import drift_markdown

    held = {"held": True, "speed_m_s": 1.5e-5}
    rows = [{"label": "shipped", "env_id": "vt_gym/DetachTomato-v0", "detached": True, "pull_s": 13.5,
             "pad_contact_points": [1, 1], "phases": {"still": held, "carried": {"held": False, "speed_m_s": 6e-5}}},
            {"label": "other", "env_id": "vt_gym/DetachWhiteGrape-v0", "detached": False, "end": "horizon"}]
    lines = drift_markdown({"rows": rows}).splitlines()
    assert lines[2] == "| shipped | DetachTomato | 13.5 | 1 / 1 | 0.015 | 0.060 (dropped) |"
    assert lines[3] == "| other | DetachWhiteGrape | not detached (horizon) | - | - | - |"


def test_turn_about_axis_recovers_a_rotation_of_the_nodes_about_the_stem():
    """The grip trace's turn of an FEM fruit: nodes turned 22.5 deg about -z (a stem below the fruit) and shifted read
    as 22.5 deg; their deformation along the axis does not enter."""
    from vt_gym.bench.grip_trace import turn_about_axis_deg

    rng = np.random.default_rng(0)
    rest = rng.normal(size=(27, 3)) * 0.01
    angle = np.radians(22.5)
    about_minus_z = np.array([[np.cos(angle), np.sin(angle), 0.0], [-np.sin(angle), np.cos(angle), 0.0], [0, 0, 1]])
    moved = rest @ about_minus_z.T + np.array([0.002, -0.001, 0.03])
    moved[:, 2] *= 0.8
    assert turn_about_axis_deg(rest, moved, np.array([0.0, 0.0, -1.0])) == pytest.approx(22.5, abs=1e-9)
    assert turn_about_axis_deg(rest, moved, np.array([0.0, 0.0, 2.0])) == pytest.approx(-22.5, abs=1e-9)
    assert turn_about_axis_deg(rest, rest, np.array([0.0, 0.0, -1.0])) == 0.0


@pytest.mark.episode
def test_fem_stability_traces_a_grip_trial_of_the_shipped_mesh_without_an_inversion():
    from vt_gym.bench.fem_stability import describe, run

    trace, info, dt = run("grip", "DetachWhiteGrape", 0, {})
    assert dt == pytest.approx(1.0 / 1440.0)  # the ringed mesh's step
    assert trace.runs == [] and trace.physics_steps > 1440  # the trial is over a second of physics steps
    assert not info["unstable"]
    line = describe(0, trace, info, dt)
    assert line.startswith("seed 0: 0 inverted physics steps in 0 runs") and line.endswith(
        f"at {trace.physics_steps * dt:.2f} s")


def test_fem_stability_refuses_an_unknown_workload_and_a_task_without_a_fruit():
    from vt_gym.bench.fem_stability import run

    with pytest.raises(ValueError, match="workload must be one of"):
        run("walk", "DetachWhiteGrape", 0, {})
    with pytest.raises(ValueError, match="holds no single FEM fruit"):
        run("baseline", "LiftGlass", 0, {})


def _trace(*scopes: tuple[str, float, float]) -> list[dict]:
    """A PyBullet profile trace of (scope, start, end) in microseconds, given as PyBullet writes it: each scope's
    B/E pair when it closes (after those of the scopes inside it), its name numbered."""
    events = []
    for k, (name, start, end) in enumerate(scopes):
        events += [{"ph": "B", "name": f"{name}{k}", "ts": start}, {"ph": "E", "name": f"{name}{k}", "ts": end}]
    return events


def test_the_fem_profile_reads_each_substeps_stages_and_the_cr_solves_iterations():
    from vt_gym.bench.fem_profile import nested_time_us, read_trace, scope_tree

    multiplies = [("multiply", 20.0 + 2 * k, 21.0 + 2 * k) for k in range(5)]
    events = _trace(
        *multiplies, ("CRSolve", 15.0, 40.0), ("solveConstraints", 10.0, 50.0),
        ("btSoftRigidCollisionAlgorithm::processCollision", 55.0, 65.0),
        ("performDiscreteCollisionDetection", 50.001, 70.0),  # PyBullet's nudge of a start equal to another's end
        ("internalSingleStepSimulation", 0.0, 100.0),
        ("multiply", 211.0, 212.0), ("CRSolve", 210.0, 220.0), ("internalSingleStepSimulation", 200.0, 300.0),
        ("CMD_REQUEST_ACTUAL_STATE", 300.0, 301.0),
    )
    roots = scope_tree(events)
    assert [r.name for r in roots] == ["internalSingleStepSimulation", "internalSingleStepSimulation",
                                       "CMD_REQUEST_ACTUAL_STATE"]
    assert [c.name for c in roots[0].children] == ["solveConstraints", "performDiscreteCollisionDetection"]
    times = read_trace(roots)
    assert times.substeps == 2 and times.step_us == 200.0
    assert times.per_substep_ms(times.step_us) == pytest.approx(0.1)
    # the direct children of a substep only (the first one's CR solve is inside solveConstraints)
    assert dict(times.stages_us) == pytest.approx(
        {"solveConstraints": 40.0, "performDiscreteCollisionDetection": 19.999, "CRSolve": 10.0})
    assert times.cr_iterations == [3, 0]  # multiplies less the two before the loop, never negative
    assert nested_time_us(roots, "CRSolve") == 35.0
    assert nested_time_us(roots, "btSoftRigidCollisionAlgorithm::processCollision") == 10.0


def test_the_fem_profile_table_pools_a_rows_windows():
    from vt_gym.reporting.speed_tables import fem_profile_markdown

    window = {"env_step_ms": 40.0, "physics_ms_per_control_step": 30.0, "profiled_step_ms_per_substep": 1.5,
              "cr_ms_per_substep": 1.0, "collision_ms_per_substep": 0.25, "cr_solves": 240,
              "cr_iterations_mean": 300.0, "cr_solves_at_cap": 240, "pad_contact_points": [9, 8]}
    idle = {**window, "env_step_ms": 20.0, "physics_ms_per_control_step": 10.0, "profiled_step_ms_per_substep": 0.5,
            "cr_ms_per_substep": 0.0, "cr_iterations_mean": 0.0, "cr_solves_at_cap": 0, "pad_contact_points": [0, 0]}
    rows = [{"label": "shipped", "env_id": "vt_gym/DetachTomato-v0", "policy": "explore", "windows": [window, idle]},
            {"label": "shipped", "env_id": "vt_gym/DetachTomato-v0", "policy": "baseline", "windows": [],
             "ended_at_s": 12.25}]
    lines = fem_profile_markdown({"rows": rows}).splitlines()
    assert lines[2] == ("| shipped | DetachTomato | explore | 30.0 | 20.0 (67 %) | 1.000 | 0.500 (50 %) | 150 (50 %) "
                        "| 0.250 | 4.2 |")
    assert lines[3] == ("| shipped | DetachTomato | baseline | ended at 12.2 s, before a window "
                        "| - | - | - | - | - | - |")


def test_the_fem_profile_times_and_profiles_real_physics_substeps():
    """Bullet's timers through PyBullet's profile logging: one control step of the tomato is its 24 substeps, each
    with one conjugate-residual solve, and the unprofiled window beside it times as many stepSimulation calls."""
    from vt_gym.bench.fem_profile import profile_policy

    result = profile_policy("vt_gym/DetachTomato-v0", 0, "explore", starts_s=(0.05,), window_steps=1)
    assert result["substeps_per_control_step"] == 24 and result["resets"] == 0
    (window,) = result["windows"]
    assert window["substeps_timed"] == window["profiled_substeps"] == window["cr_solves"] == 24
    assert 0.0 < window["physics_ms_per_control_step"] < window["env_step_ms"]
    stages = window["stages_ms_per_substep"]
    assert 0.0 < window["cr_ms_per_substep"] <= sum(stages.values()) <= window["profiled_step_ms_per_substep"]
    assert "performDiscreteCollisionDetection" in stages and len(window["pad_contact_points"]) == 2
