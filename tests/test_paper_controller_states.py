"""The paper's manipulation algorithm (Fig. 3) driven by synthetic observations.

A tiny fake world integrates the controller's actions (end-effector position, gripper
width) and draws the tactile images: a constant background plus seeded Gaussian noise of
std 7 (as TACTO and the DIGIT), a bright disc while a finger touches the object, the disc
shifted when the object slips on that finger. No simulator is involved.
"""

from __future__ import annotations

import inspect
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from vt_gym.policies import ControllerState, PaperController, load_defaults
from vt_gym.policies import paper_controller as pc
from vt_gym.specs.task_motion import TaskMotion

S = ControllerState
H, W = 48, 64
DT = 1.0 / 60.0
MAX_EE = 0.001  # m per step
MAX_WIDTH = 0.0005  # m per step
N, K = 3, 5  # reference and noise frames, small to keep the test fast
START_WIDTH = 0.0320
TOUCH_WIDTH = (0.0300, 0.0295)  # left finger touches first, right 0.5 mm later
SPEED = 0.01  # m/s, upwards
UP = (0.0, 0.0, 1.0)


def make_controller(**kw: Any) -> PaperController:
    params: dict[str, Any] = {
        "control_dt": DT,
        "max_ee_step_m": MAX_EE,
        "max_width_step_m": MAX_WIDTH,
        "motion_direction": UP,
        "motion_speed_m_s": SPEED,
        "noise_frames": K,
        "reference_frames": N,
        "settle_frames": 0,  # the literal algorithm; the settling wait has a test of its own
    }
    params.update(kw)
    return PaperController(**params)


class FakeWorld:
    """Integrates actions like the env contract says and renders two noisy DIGIT images."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.width = START_WIDTH
        self.ee = np.array([0.4, 0.0, 0.2])
        self.shift = [0, 0]  # disc offset in pixels per sensor (slip)
        yy, xx = np.mgrid[0:H, 0:W]
        self._yy, self._xx = yy, xx

    def image(self, sensor: int) -> np.ndarray:
        img = np.full((H, W, 3), 110.0)
        if self.width <= TOUCH_WIDTH[sensor] + 1e-12:
            cx = 32 + self.shift[sensor]
            disc = (self._yy - 24) ** 2 + (
                self._xx - cx
            ) ** 2 <= 10**2  # ~6.5 % of pixels
            img[disc] += 90.0
        img += self.rng.normal(0.0, 7.0, img.shape)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def obs(self) -> dict[str, np.ndarray]:
        return {
            "tactile_left": self.image(0),
            "tactile_right": self.image(1),
            "gripper_width": np.array([self.width], np.float32),
            "ee_position": self.ee.astype(np.float32),
        }

    def apply(self, action: np.ndarray) -> None:
        action = np.asarray(action, dtype=np.float64).reshape(4)
        assert np.all(np.abs(action) <= 1.0)
        self.ee = self.ee + action[:3] * MAX_EE
        self.width = max(0.0, self.width + action[3] * MAX_WIDTH)


class Recorder:
    """Runs controller and world together; remembers (state that acted, obs, action)."""

    def __init__(self, ctrl: PaperController, world: FakeWorld) -> None:
        self.ctrl, self.world = ctrl, world
        self.trace: list[tuple[ControllerState, dict[str, np.ndarray], np.ndarray]] = []

    def step(self) -> np.ndarray:
        obs = self.world.obs()
        k = self.ctrl.step_index
        action, _ = self.ctrl.predict(obs, deterministic=True)
        # the state that produced this action: the last one whose first frame is <= k
        acted = [s for first, _, s in self.ctrl.state_log if first <= k][-1]
        assert action.shape == (4,) and action.dtype == np.float32
        self.trace.append((acted, obs, action))
        self.world.apply(action)
        return action

    def run_until(self, done: Any, max_steps: int = 2000) -> None:
        for _ in range(max_steps):
            if done(self.ctrl):
                return
            self.step()
        raise AssertionError(
            f"not reached within {max_steps} steps; at {self.ctrl.state!r}"
        )

    def actions_in(self, state: ControllerState) -> list[np.ndarray]:
        return [a for s, _, a in self.trace if s is state]


def in_state(state: ControllerState) -> Any:
    return lambda ctrl: ctrl.state is state


def logged_states(ctrl: PaperController) -> list[ControllerState]:
    return [s for _, _, s in ctrl.state_log]


@pytest.fixture
def holding() -> Recorder:
    """A controller that has touched with both fingers and is manipulating."""
    rec = Recorder(make_controller(), FakeWorld())
    rec.run_until(in_state(S.MANIPULATE))
    for _ in range(12):  # move up for a while without slip
        rec.step()
    return rec


# -- states 0 -> 4 -----------------------------------------------------------------------------
def test_sequence_calibrate_reference_close_hold_manipulate() -> None:
    rec = Recorder(make_controller(), FakeWorld())
    rec.run_until(in_state(S.MANIPULATE))
    ctrl = rec.ctrl
    assert logged_states(ctrl) == [
        S.CALIBRATE_NOISE,
        S.REFERENCE,
        S.CLOSE,
        S.REFERENCE_HOLD,
        S.MANIPULATE,
    ]
    steps = [k for k, _, _ in ctrl.state_log]
    assert steps[:3] == [
        0,
        N + K,
        N + K + N,
    ]  # N + K calibration frames, N reference frames
    assert steps[4] - steps[3] == N  # N holding frames for the new reference
    for k, t, _ in ctrl.state_log:
        assert t == pytest.approx(k * DT)
    # tau_n per sensor from the noise of the images: a few grey levels, never zero
    assert ctrl.tau_n is not None and len(ctrl.tau_n) == 2
    assert all(8 / 255 < tn < 25 / 255 for tn in ctrl.tau_n)
    assert (
        ctrl.tau_d == pytest.approx(0.01) and ctrl.k_s == 1.0 and ctrl.slip_count == 0
    )
    # holding still in every state but CLOSE before manipulation started
    for state in (S.CALIBRATE_NOISE, S.REFERENCE, S.REFERENCE_HOLD):
        assert all(np.all(a == 0.0) for a in rec.actions_in(state))
    assert len(rec.actions_in(S.REFERENCE_HOLD)) == N
    # the manipulation segment starts where the hand held the object
    np.testing.assert_allclose(ctrl.segment_start, rec.world.ee, atol=1e-6)


def test_closing_uses_the_paper_speed() -> None:
    rec = Recorder(make_controller(), FakeWorld())
    rec.run_until(in_state(S.REFERENCE_HOLD))
    closing = rec.actions_in(S.CLOSE)
    expected = -0.0015 * DT / MAX_WIDTH  # 0.0015 m/s in units of the per-step maximum
    assert len(closing) > 10
    for a in closing[:-1]:  # the last CLOSE step detected touch and stops
        np.testing.assert_allclose(a, [0.0, 0.0, 0.0, expected], rtol=1e-6)
    assert np.all(closing[-1] == 0.0)
    # the width actually shrank at 0.0015 m/s until touch
    n_close = len(closing) - 1
    assert START_WIDTH - rec.world.width == pytest.approx(
        0.0015 * DT * n_close, rel=1e-6
    )


def test_waits_until_both_sensors_touched() -> None:
    rec = Recorder(make_controller(), FakeWorld())
    # run until the left finger is in contact for a few frames, the right not yet
    rec.run_until(lambda c: rec.world.width <= TOUCH_WIDTH[0] - 5 * 0.0015 * DT)
    assert rec.ctrl.state is S.CLOSE
    assert rec.ctrl.ratios[0] > 0.01  # the left sensor has detected touch ...
    assert rec.ctrl.touch_width_m is None  # ... but one sensor is not enough
    assert rec.trace[-1][2][3] < 0.0  # still closing
    rec.run_until(in_state(S.REFERENCE_HOLD))
    ctrl = rec.ctrl
    touch_obs = rec.trace[-1][1]
    # touch width = observed width at the frame where the second (right) sensor fired;
    # the right disc needs two consecutive frames (C_t), so it is just below its contact width
    assert ctrl.touch_width_m == pytest.approx(float(touch_obs["gripper_width"][0]))
    assert (
        TOUCH_WIDTH[1] - 2 * 0.0015 * DT - 1e-9
        < ctrl.touch_width_m
        <= TOUCH_WIDTH[1] + 1e-9
    )
    assert ctrl.touch_time_s == pytest.approx((len(rec.trace) - 1) * DT)


# -- slip reaction: 4 -> 5 -> 6 -> 7 -> 3 -> 4 -------------------------------------------------
@pytest.mark.parametrize("sensor", [0, 1])
def test_slip_on_either_sensor_reverses_tightens_and_doubles_tau_d(
    holding: Recorder, sensor: int
) -> None:
    rec, ctrl = holding, holding.ctrl
    start = ctrl.segment_start
    assert start is not None
    assert rec.world.ee[2] > start[2] + 10 * SPEED * DT * 0.99  # it has moved up
    width_before = rec.world.width
    rec.world.shift[sensor] = 12  # the object slides on one finger
    rec.run_until(in_state(S.REVERSE))
    assert ctrl.slip_count == 1
    assert logged_states(ctrl)[-2:] == [S.MANIPULATE, S.REVERSE]
    rec.run_until(in_state(S.MANIPULATE))
    assert logged_states(ctrl)[-6:] == [
        S.MANIPULATE,
        S.REVERSE,
        S.TIGHTEN,
        S.GAIN,
        S.REFERENCE_HOLD,
        S.MANIPULATE,
    ]
    assert ctrl.slip_count == 1
    assert ctrl.k_s == 2.0 and ctrl.tau_d == pytest.approx(0.02)
    # 5: went back to the segment start (within 0.2 mm)
    assert np.linalg.norm(rec.world.ee - start) <= 0.0002 + 1e-9
    # 6: the gripper's move(): 1 s of command latency holding still (60 frames), then exactly 1 mm at the paper's
    # 1.5 mm/s (40 frames of 0.025 mm, 0.05 of the 0.5 mm per-step maximum)
    tighten = rec.actions_in(S.TIGHTEN)
    assert len(tighten) == 60 + 40
    for a in tighten[:60]:
        np.testing.assert_array_equal(a, [0.0, 0.0, 0.0, 0.0])
    for a in tighten[60:]:
        np.testing.assert_allclose(a, [0.0, 0.0, 0.0, -0.05], rtol=1e-6)
    assert width_before - rec.world.width == pytest.approx(0.001)
    # 3 -> 4: new references with the shifted disc, so the motion continues without slip
    np.testing.assert_allclose(ctrl.segment_start, rec.world.ee, atol=1e-6)
    for _ in range(20):
        rec.step()
    assert ctrl.state is S.MANIPULATE and ctrl.slip_count == 1
    assert rec.trace[-1][2][2] == pytest.approx(SPEED * DT / MAX_EE, rel=1e-6)


def test_reverse_motion_heads_back_to_segment_start(holding: Recorder) -> None:
    rec, ctrl = holding, holding.ctrl
    start = ctrl.segment_start
    rec.world.shift[0] = 12
    rec.run_until(in_state(S.TIGHTEN))
    reverse = [(obs, a) for s, obs, a in rec.trace if s is S.REVERSE]
    assert len(reverse) >= 10  # about as many steps back as it went up
    for obs, a in reverse:
        to_start = start - obs["ee_position"].astype(np.float64)
        dist = np.linalg.norm(to_start)
        # along the line back to the start, at most the manipulation speed, no overshoot
        step = a[:3].astype(np.float64) * MAX_EE
        assert np.dot(step, to_start) > 0.0
        np.testing.assert_allclose(np.cross(step, to_start), 0.0, atol=1e-12)
        assert np.linalg.norm(step) <= min(dist, SPEED * DT) + 1e-9
        assert a[3] == 0.0


def test_no_reverse_when_task_says_so() -> None:
    rec = Recorder(make_controller(reverse_on_slip=False), FakeWorld())
    rec.run_until(in_state(S.MANIPULATE))
    for _ in range(12):
        rec.step()
    ee_before = rec.world.ee.copy()
    rec.world.shift[1] = 12
    rec.run_until(lambda c: c.slip_count == 1)
    slip_step = rec.trace[-1]
    # the slip frame goes straight to tightening (its command latency first: holding still), no motion back
    assert slip_step[0] is S.TIGHTEN
    np.testing.assert_array_equal(slip_step[2], [0.0, 0.0, 0.0, 0.0])
    assert rec.world.ee[2] >= ee_before[2]
    assert not rec.actions_in(S.REVERSE)


def test_slip_is_not_detected_from_noise_alone(holding: Recorder) -> None:
    for _ in range(200):
        holding.step()
    assert holding.ctrl.state is S.MANIPULATE and holding.ctrl.slip_count == 0
    assert max(holding.ctrl.ratios) < 0.01


# -- SB3 protocol ------------------------------------------------------------------------------
def batched(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v[None, ...] for k, v in obs.items()}


def test_batch_of_one_gives_batch_of_one_actions() -> None:
    plain, vec = make_controller(), make_controller()
    w1, w2 = FakeWorld(seed=3), FakeWorld(seed=3)
    episode_start = np.array([True])  # as SB3's evaluate_policy passes it
    for _ in range(N + K + N + 60):
        a1, _ = plain.predict(w1.obs())
        a2, state = vec.predict(
            batched(w2.obs()), state=None, episode_start=episode_start
        )
        episode_start = np.array([False])
        assert state is None
        assert a2.shape == (1, 4) and a2.dtype == np.float32
        np.testing.assert_array_equal(a1, a2[0])
        w1.apply(a1)
        w2.apply(a2[0])
    assert vec.state is S.CLOSE and plain.state is S.CLOSE
    with pytest.raises(ValueError, match="batch of 2"):
        vec.predict({k: np.concatenate([v, v]) for k, v in batched(w2.obs()).items()})


@pytest.mark.parametrize("flag", [True, np.array([True]), np.array(True)])
def test_episode_start_resets_the_state_machine(holding: Recorder, flag: Any) -> None:
    ctrl = holding.ctrl
    assert ctrl.touch_width_m is not None
    ctrl.predict(holding.world.obs(), episode_start=np.array([False]))
    assert ctrl.state is S.MANIPULATE
    action, _ = ctrl.predict(holding.world.obs(), episode_start=flag)
    assert np.all(action == 0.0)  # calibration again: holding still
    assert ctrl.state is S.CALIBRATE_NOISE and ctrl.step_index == 1
    assert ctrl.state_log == [(0, 0.0, S.CALIBRATE_NOISE)]
    assert (
        ctrl.slip_count == 0
        and ctrl.touch_width_m is None
        and ctrl.touch_time_s is None
    )
    assert ctrl.tau_n is None and ctrl.k_s == 1.0 and ctrl.ratios == (0.0, 0.0)


def test_missing_observation_key_is_named() -> None:
    obs = FakeWorld().obs()
    del obs["ee_position"]
    with pytest.raises(KeyError, match="ee_position"):
        make_controller().predict(obs)


# -- parameters --------------------------------------------------------------------------------
def test_speed_beyond_per_step_limit_is_scaled_with_one_warning() -> None:
    with pytest.warns(UserWarning, match="max_ee_step_m"):
        ctrl = make_controller(motion_speed_m_s=0.12, motion_direction=(1.0, 0.0, 1.0))
    rec = Recorder(ctrl, FakeWorld())
    rec.run_until(in_state(S.MANIPULATE))
    a = rec.step()
    np.testing.assert_allclose(a, [1.0, 0.0, 1.0, 0.0], rtol=1e-6)  # direction kept


def test_tighten_spread_over_steps_needed_by_width_limit() -> None:
    # a tightening speed beyond the per-step limit: the limit sets the pace
    ctrl = make_controller(max_width_step_m=0.0003, tighten_speed_m_s=1.0, gripper_command_latency_s=0.0)
    assert ctrl._tighten_steps == 4 and ctrl._latency_steps == 0  # ceil(1 mm / 0.3 mm)
    assert ctrl._tighten_action * 4 * 0.0003 == pytest.approx(-0.001)
    # the default pace: the paper's 1.5 mm/s, 1 mm in 0.67 s, after a command latency of 1 s
    ctrl = make_controller(max_width_step_m=0.0003)
    assert ctrl._tighten_steps == 40 and ctrl._latency_steps == 60
    assert ctrl._tighten_action * 40 * 0.0003 == pytest.approx(-0.001)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("tau_d_ini", 0.0, r"tau_d_ini must be a finite number in \(0.0, 1.0\]"),
        ("tau_d_ini", 1.5, "tau_d_ini"),
        ("noise_frames", 10.5, "noise_frames must be an integer >= 1"),
        ("reference_frames", 10.0, "reference_frames must be an integer"),
        ("reference_frames", 0, "reference_frames"),
        ("closing_speed_m_s", -0.0015, "closing_speed_m_s"),
        ("motion_speed_m_s", -0.01, "motion_speed_m_s"),
        ("tighten_step_m", -0.001, "tighten_step_m"),
        ("control_dt", 0.0, "control_dt"),
        ("motion_direction", (0.0, 0.0, 0.0), "motion_direction"),
        ("motion_direction", (1.0, 0.0), "motion_direction"),
        ("threshold_gain", float("nan"), "threshold_gain"),
        ("tau_d_max", float("nan"), "tau_d_max must be a finite number > 0.0 or inf"),
        ("tau_d_max", -1.0, "tau_d_max"),
    ],
)
def test_out_of_range_parameters_are_named(key: str, value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_controller(**{key: value})


def test_the_raised_threshold_stops_at_tau_d_max_and_inf_is_the_literal_doubling(holding: Recorder) -> None:
    rec, ctrl = holding, holding.ctrl
    for k_s, expected in ((2.0, 0.02), (4.0, 0.04), (8.0, 0.08), (64.0, 0.32), (2.0**10, 0.32)):
        ctrl.k_s = k_s
        assert ctrl.tau_d == pytest.approx(expected)
    literal = make_controller(tau_d_max=float("inf"))
    literal.k_s = 2.0**10
    assert literal.tau_d == pytest.approx(0.01 * 2.0**10)
    # a slip after the bound is reached: the detectors get the bounded threshold, not k_s * tau_d_ini
    ctrl.k_s = 32.0
    rec.world.shift[0] = 12
    rec.run_until(in_state(S.REVERSE))
    rec.run_until(in_state(S.MANIPULATE))
    assert ctrl.k_s == 64.0 and all(d.tau_d == pytest.approx(0.32) for d in ctrl._detectors)


def test_motion_direction_is_normalised() -> None:
    ctrl = make_controller(motion_direction=(0.0, 0.0, 2.0))
    np.testing.assert_allclose(ctrl.motion_direction, UP)


def test_toml_defaults_match_constructor_defaults() -> None:
    defaults = load_defaults()
    sig = inspect.signature(PaperController.__init__).parameters
    assert defaults["tau_d_ini"] == 0.01 and defaults["noise_frames"] == 100
    assert (
        defaults["reference_frames"] == 10 and defaults["closing_speed_m_s"] == 0.0015
    )
    assert defaults["tighten_step_m"] == 0.001 and defaults["threshold_gain"] == 2.0
    for key, value in defaults.items():
        assert sig[key].default == value, key
    assert "reverse_on_slip" not in defaults  # comes from the task


def fake_env(**motion: Any) -> SimpleNamespace:
    """An env with the step limits and the declared task motion (vt_gym.specs.task_motion) from_env reads."""
    declared = {"direction": (0.0, 0.0, 1.0), "speed_m_s": 0.005, "reverse_on_slip": False}
    declared.update(motion)
    base = SimpleNamespace(
        control_dt=DT,
        max_ee_step_m=MAX_EE,
        max_width_step_m=MAX_WIDTH,
        task=SimpleNamespace(),  # no spec: no task exceptions
        task_motion=TaskMotion(**declared),
    )
    return SimpleNamespace(unwrapped=base)


def test_from_env_reads_env_task_and_toml() -> None:
    ctrl = PaperController.from_env(fake_env(), reference_frames=4)
    assert (
        ctrl.control_dt == DT
        and ctrl.max_ee_step_m == MAX_EE
        and ctrl.max_width_step_m == MAX_WIDTH
    )
    assert ctrl.motion_speed_m_s == 0.005 and ctrl.reverse_on_slip is False
    assert ctrl.tau_d_ini == 0.01 and ctrl.noise_frames == 100
    assert ctrl.reference_frames == 4  # override wins
    assert math.isclose(ctrl._motion_action[2], 0.005 * DT / MAX_EE)


def test_from_env_rejects_unknown_override_listing_allowed_keys() -> None:
    with pytest.raises(
        TypeError,
        match=r"unknown PaperController parameter\(s\) \['tau_x'\]; allowed: .*tau_d_ini",
    ):
        PaperController.from_env(fake_env(), tau_x=1)


def test_from_env_names_missing_env_attribute() -> None:
    env = fake_env()
    del env.unwrapped.max_width_step_m
    with pytest.raises(AttributeError, match="max_width_step_m"):
        PaperController.from_env(env)


def test_unknown_toml_key_is_rejected(tmp_path: Any) -> None:
    path = tmp_path / "c.toml"
    path.write_text("tau_d_ini = 0.02\nfoo = 1\n")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['foo'\]"):
        pc.load_defaults(path)
    path.write_text("tau_d_ini = 0.02\n")
    assert pc.load_defaults(path) == {"tau_d_ini": 0.02}


class LaggingWorld(FakeWorld):
    """A gripper whose fingers trail the width target (as the simulated drive does) and report the target."""

    def __init__(self, seed: int = 0, lag: float = 0.5) -> None:
        super().__init__(seed)
        self.target = self.width
        self.lag = lag

    def obs(self) -> dict[str, np.ndarray]:
        out = super().obs()
        out["gripper_width_target"] = np.array([self.target], np.float32)
        return out

    def apply(self, action: np.ndarray) -> None:
        action = np.asarray(action, dtype=np.float64).reshape(4)
        self.ee = self.ee + action[:3] * MAX_EE
        self.target = max(0.0, self.target + action[3] * MAX_WIDTH)
        self.width += (1.0 - self.lag) * (self.target - self.width)


def test_touch_stops_the_gripper_motor_where_it_is() -> None:
    world = LaggingWorld()
    rec = Recorder(make_controller(), world)
    rec.run_until(in_state(S.REFERENCE_HOLD))
    target_at_touch = world.target
    rec.step()
    # Like the Franka Hand's stop(): the motor (the width target) stays, the fingers keep their squeeze.
    assert rec.actions_in(S.CLOSE)[-1][3] == 0.0
    assert world.target == target_at_touch
    assert world.width > world.target  # the lagging fingers are still pressed towards the target


def test_a_touch_stop_latency_keeps_the_fingers_closing_after_the_touch() -> None:
    """``touch_stop_latency_s``: the stop acts that long after both touches; the touch width is the touch's."""
    instant, late = FakeWorld(), FakeWorld()
    rec_instant = Recorder(make_controller(), instant)
    rec_instant.run_until(in_state(S.REFERENCE_HOLD))
    rec_late = Recorder(make_controller(touch_stop_latency_s=5 * DT), late)
    rec_late.run_until(in_state(S.REFERENCE_HOLD))
    assert rec_late.ctrl.touch_width_m == rec_instant.ctrl.touch_width_m
    assert rec_late.ctrl.touch_time_s == rec_instant.ctrl.touch_time_s
    closing = rec_late.ctrl._close_action * MAX_WIDTH  # m per frame (negative)
    assert late.width == pytest.approx(instant.width + 5 * closing)  # five more frames of closing
    assert rec_late.actions_in(S.CLOSE)[-1][3] == 0.0  # and then the stop


def test_holding_reference_waits_for_the_fingers_to_settle() -> None:
    world = LaggingWorld(lag=0.8)
    rec = Recorder(make_controller(settle_frames=3, settle_tolerance_m=1e-7), world)
    rec.run_until(in_state(S.MANIPULATE))
    waited = len(rec.actions_in(S.REFERENCE_HOLD)) - N
    assert waited >= 3
    # The reference frames were taken once the width had stopped changing.
    widths = [float(o["gripper_width"][0]) for s, o, _ in rec.trace if s is S.REFERENCE_HOLD][-N:]
    assert max(widths) - min(widths) < 1e-6


def test_a_tasks_controller_exceptions_are_validated_and_applied(tmp_path) -> None:
    """A task's exceptions (its [tasks."<env id>"] table in the controller file) sit between the TOML defaults and
    explicit overrides; unknown names refused; a task spec's own [controller] table is refused with where it goes."""
    from pathlib import Path

    import gymnasium as gym

    from vt_gym.assets import asset_path
    from vt_gym.specs.task_spec import load_task

    defaults = Path(asset_path("baselines", "paper_controller.toml")).read_text()
    controller_file = tmp_path / "paper_controller.toml"
    controller_file.write_text(defaults + '\n[tasks."vt_gym/LiftGlass-v0"]\ntau_d_ini = 0.02\n')
    assert pc.task_exceptions("vt_gym/LiftGlass-v0", controller_file) == {"tau_d_ini": 0.02}
    assert pc.task_exceptions("vt_gym/LiftEgg-v0", controller_file) == {}
    assert pc.load_defaults(controller_file) == pc.load_defaults()  # the task tables are not defaults
    controller_file.write_text(defaults + '\n[tasks."vt_gym/LiftGlass-v0"]\ntau_dd = 0.02\n')
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['tau_dd'\]; allowed: .*tau_d_ini"):
        pc.task_exceptions("vt_gym/LiftGlass-v0", controller_file)
    base = Path(load_task("lift_glass").source).read_text()
    spec_file = tmp_path / "lift_glass_controller.toml"
    spec_file.write_text(base + "\n[controller]\ntau_d_ini = 0.02\n")
    with pytest.raises(ValueError, match=r"\[controller\].*baselines/paper_controller.toml"):
        load_task(spec_file)
    bunch = gym.make("vt_gym/PickGrapeFromBunch-v0", tactile_enabled=False)
    try:  # no shipped exception: the bunch runs with the real gripper's timing, as every task
        controller = PaperController.from_env(bunch)
        defaults = pc.load_defaults()
        assert controller.gripper_command_latency_s == defaults["gripper_command_latency_s"] == 1.0
        assert controller.tighten_speed_m_s == defaults["tighten_speed_m_s"]
        assert PaperController.from_env(bunch, tighten_speed_m_s=0.03).tighten_speed_m_s == 0.03  # overrides win
    finally:
        bunch.close()
