"""The slip ground truth in ``info["contact_truth"]`` (vt_gym.sim.contact_truth): real PyBullet episodes, each test
checking it against a physical fact (a firm grip holds, a slippery egg slides by what the fingers travel over it,
the first touch is the first contact force, nothing is NaN whatever the policy does)."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pybullet
import pytest

import vt_gym
from vt_gym.bench.grip_trace import turn_about_axis_deg
from vt_gym.policies.explore import RandomExploration
from vt_gym.policies.scripted import ScriptedGrasp
from vt_gym.sim.contact_truth import ContactTruth
from vt_gym.specs.task_spec import load_task

NO_DIGITS = {"tactile_enabled": False}  # the ground truth reads the physics, not the images
THRESHOLD_M_S = 1e-3  # the default slip_speed_threshold_m_s
# The ground truth's own tests lift and pull at 5 mm/s, five times its threshold, as the tasks did before issue #15:
# at the tasks' 1 mm/s (fitted to Table I durations) a fully sliding object slides at the threshold itself (README).
PULL = {"motion_speed_m_s": 0.005}
PER_FINGER = ("touching", "normal_force_n", "first_touch_time_s", "first_touch_force_n", "slip_speed_m_s",
              "slip_distance_m", "slipping")


def _scripted(env: gym.Env, **overrides: Any) -> ScriptedGrasp:
    return ScriptedGrasp.from_env(env, **{"closing_speed_m_s": 0.02, "settle_s": 0.3, **overrides})


def _step_until(env: gym.Env, policy: ScriptedGrasp, obs: dict, phase: str, max_steps: int = 300):
    """Step the scripted policy until it reaches ``phase``; returns the last observation and every info on the way."""
    infos = []
    for _ in range(max_steps):
        action, _ = policy.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        infos.append(info)
        assert not terminated, info.get("termination_cause", info["damage_cause"])
        if policy.phase == phase:
            return obs, infos
    raise AssertionError(f"the scripted grasp did not reach {phase!r} in {max_steps} steps")


def _gel_frame(env: gym.Env, point_m) -> list[np.ndarray]:
    """``point_m`` in each gel's frame [left, right] (x, y in the gel plane, z along its normal)."""
    out = []
    for position, quaternion in env.unwrapped.scene.robot.gel_poses():
        rotation = np.array(pybullet.getMatrixFromQuaternion(quaternion)).reshape(3, 3)
        out.append((np.asarray(point_m) - position) @ rotation)
    return out


def _assert_consistent(truth: dict[str, Any], time_s: float) -> None:
    """What holds for every step: finite numbers of the documented kinds and the definitions' implications."""
    for key in PER_FINGER:
        assert len(truth[key]) == 2, key
    for i in (0, 1):
        force, speed, distance = truth["normal_force_n"][i], truth["slip_speed_m_s"][i], truth["slip_distance_m"][i]
        assert all(isinstance(v, float) and math.isfinite(v) for v in (force, speed, distance)), truth
        assert isinstance(truth["touching"][i], bool) and isinstance(truth["slipping"][i], bool)
        assert truth["touching"][i] == (force > 0.0), truth
        assert speed >= 0.0 and distance >= 0.0
        if not truth["touching"][i]:
            assert speed == 0.0 and not truth["slipping"][i], truth
        if truth["slipping"][i]:
            assert speed > truth["slip_speed_threshold_m_s"], truth
        first_time, first_force = truth["first_touch_time_s"][i], truth["first_touch_force_n"][i]
        assert (first_time is None) == (first_force is None)
        if first_time is not None:
            assert first_time <= time_s + 1e-12 and math.isfinite(first_force) and first_force > 0.0


# ------------------------------------------------------------------------------------------------ rigid objects
def test_a_firm_grip_touches_with_both_fingers_and_does_not_slip_still_or_lifting():
    env = gym.make("vt_gym/LiftEgg-v0", **PULL, **NO_DIGITS)
    try:
        obs, _ = env.reset(seed=0)
        policy = _scripted(env)  # closes, squeezes 4 mm (about 4.7 N a finger on the egg), holds 0.3 s, lifts
        obs, _ = _step_until(env, policy, obs, "settle")
        _, infos = _step_until(env, policy, obs, "move")
        for _ in range(90):  # 1.5 s of lifting at 5 mm/s
            action, _ = policy.predict(obs)
            obs, _, terminated, _, info = env.step(action)
            infos.append(info)
            assert not terminated
        assert infos[-1]["object"]["lift_m"] > 0.005, "the egg goes up with the fingers"
        for info in infos:
            truth = info["contact_truth"]
            _assert_consistent(truth, info["time_s"])
            assert truth["touching"] == [True, True]
            assert min(truth["normal_force_n"]) > 2.0
            assert truth["slipping"] == [False, False]
        # measured: the creep of a firm grip in the compliant hand, 0.31 mm/s for the one step in which the egg leaves
        # its cup, up to 0.17 mm/s otherwise (0.22 and 0.05 mm/s with the joint-controlled arm); it depends on where
        # the fingers hold the egg: 0.42-0.47 mm/s for this seed's grasp offsets since issue #15 item 3 drew the
        # pre-grasp jitter (+-2 mm) after the egg's mass (the bound was 0.4x the threshold for the one offset before)
        speeds = [max(info["contact_truth"]["slip_speed_m_s"]) for info in infos]
        assert max(speeds) < 0.5 * THRESHOLD_M_S, sorted(speeds)[-3:]
        assert max(infos[-1]["contact_truth"]["slip_distance_m"]) < 1e-4  # over 1.8 s of holding and lifting
    finally:
        env.close()


def _sliding_egg(**overrides: Any):
    """A slippery egg (friction 0.08) in a 1 mm squeeze: the fingers slide up over it while it stays in its cup."""
    env = gym.make("vt_gym/LiftEgg-v0", friction=0.08, **NO_DIGITS, **{**PULL, **overrides})
    obs, _ = env.reset(seed=0)
    policy = _scripted(env, squeeze_m=0.001)
    obs, infos = _step_until(env, policy, obs, "move")
    return env, policy, obs, infos[-1]


def test_a_sliding_egg_slips_by_its_displacement_relative_to_the_fingers():
    env, policy, obs, info = _sliding_egg()
    try:
        scene = env.unwrapped.scene
        start = _gel_frame(env, scene.object_position_m())
        distance0 = info["contact_truth"]["slip_distance_m"]
        infos = []
        for _ in range(150):  # 2.5 s of the fingers moving up at 5 mm/s
            action, _ = policy.predict(obs)
            obs, _, terminated, _, info = env.step(action)
            infos.append(info)
            assert not terminated
        end = _gel_frame(env, scene.object_position_m())
        truth = infos[-1]["contact_truth"]
        assert truth["touching"] == [True, True]
        for i in (0, 1):
            moved = end[i] - start[i]  # the egg's centre in the gel's frame: the relative displacement
            tangential = math.hypot(moved[0], moved[1])
            assert tangential > 0.01, "the fingers slid a centimetre over the egg"
            slid = truth["slip_distance_m"][i] - distance0[i]
            # path length >= net displacement; stick-slip jitter and the egg's wobble add a few per cent (measured 4 %)
            assert tangential * 0.98 <= slid <= tangential * 1.10, (i, slid, tangential)
            speeds = np.array([info["contact_truth"]["slip_speed_m_s"][i] for info in infos])
            slipping = np.array([info["contact_truth"]["slipping"][i] for info in infos])
            assert slipping.mean() >= 0.85, "it slips on all but the stick steps of the stick-slip (measured 90 %)"
            # the mean speed is the displacement over the time
            assert np.mean(speeds) == pytest.approx(slid / (len(infos) * env.unwrapped.control_dt), rel=1e-9)
    finally:
        env.close()


@pytest.mark.parametrize("min_duration_s", [0.0, 1.0 / 30.0, 0.1])
def test_slipping_waits_for_the_minimum_duration(min_duration_s: float):
    """The speed crosses the threshold as the slide starts; ``slipping`` follows after the minimum duration."""
    env, policy, obs, _ = _sliding_egg(slip_min_duration_s=min_duration_s)
    try:
        truths = []
        for _ in range(30):
            action, _ = policy.predict(obs)
            obs, *_, info = env.step(action)
            truths.append(info["contact_truth"])
        assert truths[0]["slip_min_duration_s"] == min_duration_s
        left = [t["slip_speed_m_s"][0] > THRESHOLD_M_S for t in truths]
        onset = left.index(True)
        steps = max(1, round(min_duration_s / env.unwrapped.control_dt))  # 1, 2, 6 control steps at 60 Hz
        assert all(left[onset:onset + steps]), "a steady slide"
        assert [t["slipping"][0] for t in truths[onset:onset + steps]] == [False] * (steps - 1) + [True]
    finally:
        env.close()


def test_the_slip_distance_restarts_when_the_width_target_changes():
    env, policy, obs, _ = _sliding_egg()
    try:
        for _ in range(30):
            action, _ = policy.predict(obs)
            obs, *_, info = env.step(action)
        before = info["contact_truth"]
        assert min(before["slip_distance_m"]) > 0.001
        lift = np.array([0.0, 0.0, policy.motion_action[2], 0.0], dtype=np.float32)
        _, *_, info = env.step(lift + np.array([0, 0, 0, -0.1], dtype=np.float32))  # a tighten: a new reference
        assert info["contact_truth"]["slip_distance_m"] == [0.0, 0.0]
        _, *_, info = env.step(lift)  # the width target stands: the slip counts from here
        truth = info["contact_truth"]
        for i in (0, 1):
            assert truth["slip_distance_m"][i] == pytest.approx(truth["slip_speed_m_s"][i] * env.unwrapped.control_dt)
            assert truth["slip_distance_m"][i] > 0.0
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ["vt_gym/LiftGlass-v0", "vt_gym/UnplugRoughConnector-v0"])
def test_the_first_touch_is_the_first_step_with_a_normal_force(env_id: str):
    env = gym.make(env_id, **NO_DIGITS)
    try:
        obs, info = env.reset(seed=3)
        infos = [info]
        policy = _scripted(env, squeeze_m=0.001)
        _, more = _step_until(env, policy, obs, "settle")
        infos += more
        for i in (0, 1):
            first = next(k for k, inf in enumerate(infos) if inf["finger_normal_forces_n"][i] > 0.0)
            assert first > 0, "the fingers start open"
            for k, inf in enumerate(infos):
                truth = inf["contact_truth"]
                if k < first:
                    assert truth["first_touch_time_s"][i] is None and not truth["touching"][i]
                else:
                    assert truth["first_touch_time_s"][i] == infos[first]["time_s"]
                    assert truth["first_touch_force_n"][i] == infos[first]["finger_normal_forces_n"][i]
            assert infos[first]["contact_truth"]["touching"][i]
            # the task's contact event needs both fingers: it is not before either finger's first touch
            assert infos[-1]["contact_time_s"] >= infos[first]["time_s"]
    finally:
        env.close()


def test_an_unstable_step_reports_zeros_not_nan():
    env = gym.make("vt_gym/LiftGlass-v0", **NO_DIGITS)
    try:
        obs, _ = env.reset(seed=0)
        _step_until(env, _scripted(env, squeeze_m=0.001), obs, "settle")
        scene = env.unwrapped.scene
        scene.client.resetBasePositionAndOrientation(scene.object.body_id, [float("nan")] * 3, [0, 0, 0, 1])
        *_, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
        assert terminated and info["unstable"]
        truth = info["contact_truth"]
        _assert_consistent(truth, info["time_s"])
        assert truth["touching"] == [False, False] and truth["slip_speed_m_s"] == [0.0, 0.0]
        assert truth["slip_distance_m"] == [0.0, 0.0] and truth["slipping"] == [False, False]
        assert all(t is not None for t in truth["first_touch_time_s"]), "the touch happened; the record stays"
    finally:
        env.close()


def test_a_new_subtask_restarts_the_first_touches():
    """What the env does at each ``subtask_start`` (the bunch's berries), on a real grip: a finger touching at the
    start touches first then; one that is not has its first touch still to come."""
    env = gym.make("vt_gym/LiftEgg-v0", **NO_DIGITS)
    try:
        obs, _ = env.reset(seed=0)
        obs, _ = _step_until(env, _scripted(env), obs, "settle")
        u = env.unwrapped
        truth = ContactTruth(u.task.spec.contact_truth, u.control_dt)
        truth.update(u.scene, 1.0, unstable=False)
        assert truth.first_touch_time_s == [1.0, 1.0]
        env.step(np.zeros(4, dtype=np.float32))
        truth.update(u.scene, 2.0, unstable=False)
        truth.start_subtask(2.0)  # touching at the start of the subtask: its first touch is now
        assert truth.first_touch_time_s == [2.0, 2.0] and truth.first_touch_force_n == truth.normal_force_n
        for _ in range(30):  # open the gripper
            env.step(np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32))
        truth.update(u.scene, 3.0, unstable=False)
        assert truth.touching == [False, False]
        truth.start_subtask(3.0)
        assert truth.first_touch_time_s == [None, None] and truth.first_touch_force_n == [None, None]
    finally:
        env.close()


# ------------------------------------------------------------------------------------------------ parameters
def test_the_thresholds_are_task_parameters():
    env = gym.make("vt_gym/LiftGlass-v0", slip_speed_threshold_m_s=0.002, slip_min_duration_s=0.05, **NO_DIGITS)
    try:
        _, info = env.reset(seed=0)
        assert info["contact_truth"]["slip_speed_threshold_m_s"] == 0.002
        assert info["contact_truth"]["slip_min_duration_s"] == 0.05
    finally:
        env.close()
    defaults = gym.make("vt_gym/LiftGlass-v0", **NO_DIGITS)
    try:
        truth = defaults.reset(seed=0)[1]["contact_truth"]
        assert (truth["slip_speed_threshold_m_s"], truth["slip_min_duration_s"]) == (1e-3, 1.0 / 30.0)
    finally:
        defaults.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"slip_speed_threshold_m_s": 0.0}, r"slip_speed_threshold_m_s must be a finite number in \(0.0, 1.0\], got 0"),
        ({"slip_speed_threshold_m_s": "fast"}, "slip_speed_threshold_m_s must be a finite number"),
        ({"slip_speed_threshold_m_s": math.nan}, "slip_speed_threshold_m_s must be a finite number"),
        ({"slip_min_duration_s": -0.1}, r"slip_min_duration_s must be a number in \[0.0, 1.0\], got -0.1"),
        ({"slip_min_duration_s": 2}, r"slip_min_duration_s must be a number in \[0.0, 1.0\], got 2"),
        ({"slip_min_duration_s": True}, "slip_min_duration_s must be a number"),
    ],
)
def test_bad_thresholds_are_refused_by_name(kwargs: dict[str, Any], message: str):
    with pytest.raises(ValueError, match=message):
        gym.make("vt_gym/LiftEgg-v0", **kwargs)


# ------------------------------------------------------------------------------------------------ FEM bodies
def _nodes_in_gel_frames(env: gym.Env) -> list[np.ndarray]:
    """The fruit's nodes in each gel's frame [left, right]."""
    return _gel_frame(env, env.unwrapped.scene.object.nodes_m())


# The coarse grape mesh (the task's default before its mesh was ringed), turned so that each pad faces an edge: one
# node per pad, whose path over the gel the test below follows on its own.
COARSE_GRAPE = {"grip_pole_rings": False, "mesh_turn_deg": 22.5, "time_step_s": 1.0 / 720.0, "substeps": 12}


@pytest.mark.episode
def test_a_gripped_grape_touches_holds_and_slips_with_a_slippery_skin():
    """A firm squeeze holds the grape still on its stem. With a slippery skin and a light squeeze the fingers slide
    over it as they pull, by the pull less the hand's lag (the berry stays on its pedicel). Either way the berry, its
    coarse mesh turned so that each pad faces an edge, does not turn about its stem."""
    for friction, slides in ((0.6, False), (0.15, True)):
        env = gym.make("vt_gym/DetachWhiteGrape-v0", friction=friction, **COARSE_GRAPE, **PULL, **NO_DIGITS)
        try:
            obs, _ = env.reset(seed=0)
            spawned = env.unwrapped.scene.object.nodes_m()
            policy = _scripted(env, squeeze_m=0.004 if not slides else 0.0005, closing_speed_m_s=0.04)
            obs, held = _step_until(env, policy, obs, "move")
            for info in held:
                _assert_consistent(info["contact_truth"], info["time_s"])
            assert held[-1]["contact_truth"]["touching"] == [True, True]
            assert held[-1]["contact_truth"]["slipping"] == [False, False], "squeezed and still"
            pulled, path = [], np.zeros(2)
            last = _nodes_in_gel_frames(env)
            pressed = [int(np.argmin(np.abs(frame[:, 2]))) for frame in last]  # the node on each gel
            for _ in range(40):
                action, _ = policy.predict(obs)
                obs, _, terminated, _, info = env.step(action)
                pulled.append(info)
                _assert_consistent(info["contact_truth"], info["time_s"])
                assert not terminated and info["contact_truth"]["touching"] == [True, True]
                now = _nodes_in_gel_frames(env)
                path += [math.hypot(*(n[k] - b[k])[:2]) for n, b, k in zip(now, last, pressed)]
                last = now
            speeds = np.array([info["contact_truth"]["slip_speed_m_s"] for info in pulled])
            slid = np.array(pulled[-1]["contact_truth"]["slip_distance_m"]) - held[-1]["contact_truth"][
                "slip_distance_m"]
            # the pressed node's own path over the gel, followed here independently: the node nearest to the gel
            # plane as the pull starts (it stays the one PyBullet reports the contact at)
            np.testing.assert_allclose(slid, path, rtol=0.05, atol=2e-5)
            berry = env.unwrapped.scene.object
            assert abs(turn_about_axis_deg(spawned, berry.nodes_m(), berry.stem_direction)) < 2.0
            if slides:
                both = [all(info["contact_truth"]["slipping"]) for info in pulled]
                # the compliant hand lags the pull by a few steps (measured: 9 steps, 0.15 s), then slides without stop
                onset = both.index(True)
                assert onset <= 12 and all(both[onset:]), both
                pull_after_lag_m = PULL["motion_speed_m_s"] * (len(pulled) - onset) * env.unwrapped.control_dt
                assert path.min() > 0.9 * pull_after_lag_m, "the fingers slid over the berry by about the pull"
                assert pulled[-1]["object"]["detached"] == 0.0, "the stem held the berry back"
            else:  # measured: up to 0.15 mm/s of creep in the grip
                assert speeds.max() < 0.3 * THRESHOLD_M_S
                assert not any(any(info["contact_truth"]["slipping"]) for info in pulled)
        finally:
            env.close()


@pytest.mark.episode
@pytest.mark.xfail(strict=True, reason="the ringed mesh's pole node leaves and touches the pad from one control step "
                   "to the next in a firm hold, read as slip (docs/limits.md, Contact and FEM)")
def test_a_firm_grip_on_the_shipped_ringed_grape_reads_no_slip():
    env = gym.make("vt_gym/DetachWhiteGrape-v0", friction=0.6, **PULL, **NO_DIGITS)
    try:
        obs, _ = env.reset(seed=0)
        policy = _scripted(env, squeeze_m=0.004, closing_speed_m_s=0.04)
        obs, _ = _step_until(env, policy, obs, "move")
        speeds = []
        for _ in range(40):
            action, _ = policy.predict(obs)
            obs, _, terminated, _, info = env.step(action)
            assert not terminated and info["contact_truth"]["touching"] == [True, True]
            speeds.append(info["contact_truth"]["slip_speed_m_s"])
        assert np.max(speeds) < 0.3 * THRESHOLD_M_S, f"up to {np.max(speeds) * 1e3:.2f} mm/s in a grip that holds"
    finally:
        env.close()


def test_the_bunch_reports_the_contact_truth_of_its_target():
    env = gym.make("vt_gym/PickGrapeFromBunch-v0", **NO_DIGITS)
    try:
        _, info = env.reset(seed=0)
        infos = [info]
        for _ in range(3):  # the approach to the first berry
            infos.append(env.step(np.zeros(4, dtype=np.float32))[-1])
        for info in infos:
            truth = info["contact_truth"]
            _assert_consistent(truth, info["time_s"])
            assert truth["touching"] == [False, False] and truth["first_touch_time_s"] == [None, None]
    finally:
        env.close()


# ------------------------------------------------------------------------------------------------ every env
def _explore_steps(env_id: str) -> int:
    task = load_task(gym.spec(env_id).kwargs["task"])
    if task.kind == "pick_from_bunch":
        return 500  # the transit from the park pose (~290 steps) and the approach (~83), then the first berry squeezed
    return 120 if task.physics.deformable else 400


def _is_fem(env_id: str) -> bool:
    return load_task(gym.spec(env_id).kwargs["task"]).physics.deformable


@pytest.mark.parametrize(
    "env_id", [pytest.param(e, marks=pytest.mark.episode if _is_fem(e) else ()) for e in vt_gym.ENV_IDS])
def test_values_are_finite_on_every_step_of_an_exploring_episode(env_id: str):
    """Random motion with the gripper closing at full speed: hard squeezes, crushed objects, episodes ended early."""
    env = gym.make(env_id, **NO_DIGITS)
    policy = RandomExploration(seed=1)
    touched = 0
    try:
        obs, info = env.reset(seed=1)
        _assert_consistent(info["contact_truth"], info["time_s"])
        for _ in range(_explore_steps(env_id)):
            action, _ = policy.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            _assert_consistent(info["contact_truth"], info["time_s"])
            touched += all(info["contact_truth"]["touching"])
            if terminated or truncated:
                obs, info = env.reset()
                _assert_consistent(info["contact_truth"], info["time_s"])
        assert touched > 0, "the closing gripper reached the object with both fingers"
    finally:
        env.close()
