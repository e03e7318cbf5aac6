"""The Franka Hand's two commands (vt_gym.sim.franka_hand): the drive laws alone, then the grasp on the rough plug."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vt_gym  # noqa: F401 - registers the ids
from vt_gym.sim.franka_hand import (
    GRASP_CONTACT_FORCE_N,
    GRASP_STALL_TIME_S,
    GraspDrive,
    MoveDrive,
)
from vt_gym.sim.robot import RobotParams, width_command_low_m

K_N_M, DAMPING_N_S_M, MAX_FORCE_N, STROKE_M, DT_S = 4000.0, 50.0, 70.0, 0.08, 1.0 / 120.0


def _grasp_drive(**kwargs) -> GraspDrive:
    drive = GraspDrive(K_N_M, DAMPING_N_S_M, MAX_FORCE_N, STROKE_M, time_step_s=DT_S, **kwargs)
    drive.reset(0.02)
    return drive


def _block(drive: GraspDrive, width_m: float, command_m: float) -> None:
    """Hold the fingers still at ``width_m`` with the command at ``command_m`` until the grasp takes over."""
    drive.set(command_m)
    for _ in range(int(np.ceil(GRASP_STALL_TIME_S / DT_S)) + 1):
        drive.finger_force_n(width_m, 0.0)


def test_move_is_the_spring_to_a_command_within_the_stroke():
    drive = MoveDrive(K_N_M, DAMPING_N_S_M, MAX_FORCE_N, STROKE_M)
    drive.reset(0.004)
    drive.change(-0.01)
    assert drive.command_m == 0.0  # a move stops at the end of the stroke
    assert drive.finger_force_n(0.0045, -0.001) == pytest.approx(K_N_M * -0.0045 / 2 + DAMPING_N_S_M * 0.001)
    drive.change(1.0)
    assert drive.command_m == STROKE_M
    assert drive.finger_force_n(0.0, 0.0) == MAX_FORCE_N  # clipped to the force limit
    assert not drive.grasping and drive.grasp_force_n == 0.0


def test_grasp_blocks_only_on_a_stalled_push():
    drive = _grasp_drive()
    drive.set(0.0199)  # free closing: the spring pushes less than the contact threshold
    drive.finger_force_n(0.02, 0.0)
    assert drive.grasp_width_m is None
    drive.set(0.018)  # a drive starting from rest pushes hard for a moment, then the fingers move
    assert -drive.finger_force_n(0.02, 0.0) > GRASP_CONTACT_FORCE_N
    drive.finger_force_n(0.0199, -0.02)
    assert drive.grasp_width_m is None
    _block(drive, 0.02, 0.019)  # still fingers, pushing with 2 N: blocked
    assert drive.grasp_width_m == pytest.approx(0.02) and drive.grasping


def test_grasp_holds_its_force_whatever_the_width_and_a_narrower_command_raises_it():
    drive = _grasp_drive()
    _block(drive, 0.008, 0.007)
    switched = drive.grasp_force_n
    assert switched == pytest.approx(K_N_M * 0.001 / 2)  # the spring's force at the switch: no jump
    for width_m in (0.008, 0.006, 0.004):  # the object gives: the force stays
        assert drive.finger_force_n(width_m, 0.0) == pytest.approx(-switched)
    drive.change(-0.001)  # the paper's 1 mm tightening
    assert drive.grasp_force_n == pytest.approx(switched + K_N_M * 0.0005)
    drive.change(-1.0)  # nothing clamps the command at 0: it stops where the force reaches the limit
    assert drive.grasp_force_n == MAX_FORCE_N
    assert drive.command_m == pytest.approx(drive.zero_force_command_m - 2 * MAX_FORCE_N / K_N_M)
    assert drive.command_m < 0.0


def test_a_grasp_from_the_width_asks_for_the_moves_spring_force_where_the_fingers_are():
    """``force_from="width"``: a narrower command asks for k/2 (width - command), never less than the force held."""
    drive = _grasp_drive(force_from="width")
    _block(drive, 0.008, 0.007)
    assert drive.grasp_force_n == pytest.approx(K_N_M * 0.001 / 2)  # 2 N, as under "command"
    drive.finger_force_n(0.0075, 0.0)  # the object gives 0.5 mm under the held force
    drive.change(-0.001)  # the spring at 7.5 mm to a 6 mm command: 3 N (the command rule asks for 4 N)
    assert drive.grasp_force_n == pytest.approx(K_N_M * 0.0015 / 2)
    drive.finger_force_n(0.006, 0.0)  # it gives 1.5 mm more: the spring would ask for less than the grasp holds
    drive.change(-0.001)
    assert drive.grasp_force_n == pytest.approx(K_N_M * 0.0015 / 2)
    drive.change(-0.001)  # the object stays at 6 mm: the spring to a 4 mm command, 4 N
    assert drive.grasp_force_n == pytest.approx(K_N_M * 0.002 / 2)
    drive.change(-0.001)  # ... and from there the full 2 N per mm of a rigid object
    assert drive.grasp_force_n == pytest.approx(K_N_M * 0.003 / 2)
    drive.change(-1.0)  # nothing clamps the command at 0 under this rule either
    assert drive.grasp_force_n == MAX_FORCE_N and drive.command_m < 0.0
    drive.change(0.001)  # opening asks for less force, as under "command"
    assert drive.grasp_force_n == pytest.approx(MAX_FORCE_N - K_N_M * 0.0005)


def test_grasp_reports_its_epsilon_band_and_releases_on_opening():
    drive = _grasp_drive(epsilon_inner_m=0.002, epsilon_outer_m=0.001)
    _block(drive, 0.008, 0.007)
    drive.finger_force_n(0.0061, 0.0)
    assert drive.grasping
    drive.finger_force_n(0.0059, 0.0)  # squeezed past the inner band: a failed grasp that keeps its force
    assert not drive.grasping and drive.grasp_force_n > 0.0
    drive.change(0.0005)  # opening asks for less force ...
    assert drive.grasp_width_m is not None and drive.grasp_force_n == pytest.approx(1.0)
    drive.change(0.001)  # ... and where that reaches 0 it is a move again
    assert drive.grasp_width_m is None and drive.grasp_force_n == 0.0


def test_the_width_command_range_follows_the_gripper_command():
    assert width_command_low_m(RobotParams()) == 0.0
    grasp = RobotParams(gripper_command="grasp")
    assert width_command_low_m(grasp) == pytest.approx(-2 * 70.0 / 4000.0)
    with pytest.raises(ValueError, match="gripper_command"):
        gym.make("vt_gym/LiftEgg-v0", gripper_command="force")


def _squeeze(gripper_command: str, force_n: float = 0.0, hold_steps: int = 30):
    """Close on the rough plug at full speed until the grasp asks for ``force_n`` (a move: until its command is 0),
    then hold; returns the last info and whether every observation lay in the space."""
    env = gym.make("vt_gym/UnplugRoughConnector-v0", tactile_enabled=False, gripper_command=gripper_command)
    try:
        obs, info = env.reset(seed=0)
        in_space = env.observation_space.contains(obs)
        for _ in range(200):
            if (info["gripper_width_target_m"] == 0.0 if gripper_command == "move"
                    else info["gripper_grasp_force_n"] >= force_n):
                break
            obs, _, _, _, info = env.step(np.array([0, 0, 0, -0.2], np.float32))
            in_space = in_space and env.observation_space.contains(obs)
        for _ in range(hold_steps):
            obs, _, terminated, _, info = env.step(np.zeros(4, np.float32))
            in_space = in_space and env.observation_space.contains(obs)
            assert not terminated
        return info, in_space
    finally:
        env.close()


@pytest.mark.episode
def test_a_grasp_squeezes_the_rough_plug_past_the_moves_ceiling_with_the_force_it_holds():
    moved, _ = _squeeze("move")
    grasped, in_space = _squeeze("grasp", 12.0)
    ceiling_n = float(np.max(moved["finger_normal_forces_n"]))
    assert grasped["gripper_grasping"] and grasped["gripper_width_target_m"] < 0.0 and in_space
    forces = np.asarray(grasped["finger_normal_forces_n"])
    assert forces.min() > ceiling_n  # both fingers press harder than a move's command of 0 lets them
    # the contact balances the joint force the hand holds (a tenth for the hand's centring and the pads' tilt)
    assert forces.mean() == pytest.approx(grasped["gripper_grasp_force_n"], rel=0.1)


@pytest.fixture(scope="module")
def squeezed_to_the_limit():
    """``python -m vt_gym.bench.grip_force`` on the rough plug: a grasp to 70 N with the converged contact solve,
    and with the default 30 solver iterations (run once, asserted by the tests below)."""
    from vt_gym.bench.grip_force import measure_grip

    base = {"gripper_command": "grasp"}
    return (measure_grip("vt_gym/UnplugRoughConnector-v0", 0, {**base, "solver_iterations": 200}),
            measure_grip("vt_gym/UnplugRoughConnector-v0", 0, base))


@pytest.mark.episode
def test_a_converged_grasp_holds_the_rough_plug_at_the_hands_70_n(squeezed_to_the_limit):
    converged, _ = squeezed_to_the_limit
    assert converged["held"] and not converged["ended"] and not converged["damaged"]
    assert converged["grasp_force_n"] == 70.0
    left, right = converged["grip_n"]
    assert min(left, right) > 0.95 * 70.0 and max(left, right) / min(left, right) < 1.05  # the fingers agree
    assert 0.0 < converged["width_m"] < 0.0072  # the 7.2 mm plug, pressed into both 3 mm pads
    left_mm, right_mm = (1e3 * d for d in converged["pad_overlap_m"])
    assert 0.0 < left_mm < 3.5 and 0.0 < right_mm < 3.5 and max(left_mm, right_mm) / min(left_mm, right_mm) < 1.2


@pytest.mark.episode
def test_a_grasp_from_the_width_also_reaches_the_hands_70_n_on_the_rough_plug():
    """``grasp_force_from="width"`` adds less per millimetre as the pads give, but nothing clamps it at 0 either."""
    from vt_gym.bench.grip_force import measure_grip

    grip = measure_grip("vt_gym/UnplugRoughConnector-v0", 0,
                        {"gripper_command": "grasp", "grasp_force_from": "width", "solver_iterations": 200})
    assert grip["held"] and not grip["damaged"] and grip["grasp_force_n"] == 70.0
    assert min(grip["grip_n"]) > 0.95 * 70.0
    # the command went further below 0 than the command rule's floor from the blocked width: the pads gave
    assert grip["width_command_m"] < -2 * 70.0 / 4000.0 + 0.0072


@pytest.mark.episode
def test_the_default_solver_lets_a_hard_grasp_squeeze_the_plug_out(squeezed_to_the_limit):
    """The known limit the converged solve removes (docs/robot.md): at 30 iterations the two pads' overlaps differ
    several-fold, the plug tilts, and a grasp past about 15-40 N pushes it out of the fingers."""
    _, default = squeezed_to_the_limit
    assert not default["held"]


def test_grip_force_bench_prints_each_fingers_grip(capsys, monkeypatch):
    from vt_gym.bench import grip_force

    result = {"env_id": "vt_gym/UnplugRoughConnector-v0", "seed": 0, "env_kwargs": {"gripper_command": "grasp"},
              "closing_s": 4.3, "grip_n": [69.9, 70.1], "grasp_force_n": 70.0, "width_m": 0.00171,
              "width_command_m": -0.029, "held": True, "pad_contact_points": [4, 4], "pad_overlap_m": [0.0027, 0.0028],
              "damaged": False, "ended": ""}
    monkeypatch.setattr(grip_force, "measure_grip", lambda *args: result)
    assert grip_force.main(["UnplugRoughConnector", "0", "gripper_command=grasp"]) == 0
    out = capsys.readouterr().out
    assert "gripper_command=grasp: grip 69.9 / 70.1 N (fingers x1.00 apart)" in out and out.rstrip().endswith("held")
    assert grip_force.main([]) == 2
