"""The detection report: scoring rules on synthetic series with hand-computed answers, the optical-flow detector on
synthetic textures, plug-ins mirroring the paper's controller on a fake world, and one real end-to-end run of
``vt-gym detection-report`` (one rigid task, one seed, a one-point sweep; about a minute, marked slow).
"""

from __future__ import annotations

import csv
import json
import math

import cv2
import numpy as np
import pytest

from vt_gym.cli import main
from vt_gym.detection.optical_flow import OpticalFlowDetector
from vt_gym.evaluation.detection_ratios import frame_ratios, ratio_markdown, ratio_spread
from vt_gym.evaluation.detection_report import DEFAULT_SWEEP, parse_sweep, sweep_points
from vt_gym.evaluation.detection_scoring import (
    Interval,
    MatchResult,
    detection_steps,
    either,
    flags_from_runs,
    latency_stats,
    match_detections,
    merge_intervals,
    precision_recall_f1,
    runs,
    score_touch,
    scored_intervals,
    true_intervals,
)
from vt_gym.evaluation.detection_summary import detector_traces, replica_agrees, score_episode
from vt_gym.evaluation.detector_plugins import DetectorMirror, DetectorSpec, resolve_detector
from vt_gym.policies import ControllerState, PaperController

DT = 0.1  # synthetic series: 10 steps per second, so step k is at k/10 s


def times(n: int) -> list[float]:
    return [k * DT for k in range(n)]


def flags(n: int, *spans: tuple[int, int]) -> list[bool]:
    out = [False] * n
    for a, b in spans:
        for k in range(a, b + 1):
            out[k] = True
    return out


# -- scoring: intervals ------------------------------------------------------------------------------------------
def test_runs_detection_steps_and_either():
    assert runs([0, 1, 1, 0, 1]) == [(1, 2), (4, 4)]
    assert runs([]) == [] and runs([1, 1]) == [(0, 1)]
    assert flags_from_runs([(1, 2), (4, 4)], 6) == [False, True, True, False, True, False]
    assert runs(flags_from_runs(runs([0, 1, 1, 0, 1]), 5)) == [(1, 2), (4, 4)]
    assert detection_steps([0, 1, 1, 0, 0, 1, 0]) == [1, 5]  # a run of fires is one detection
    assert either([1, 0, 0], [0, 0, 1]) == [True, False, True]
    with pytest.raises(ValueError, match="lengths differ"):
        either([1], [1, 0])


def test_true_intervals_join_runs_closer_than_the_merge_gap():
    t = times(20)
    s = flags(20, (2, 4), (6, 7), (12, 12))  # gaps: 4 -> 6 is 0.2 s, 7 -> 12 is 0.5 s
    assert [(i.start, i.end) for i in true_intervals(t, s, merge_gap_s=0.0)] == [(2, 4), (6, 7), (12, 12)]
    joined = true_intervals(t, s, merge_gap_s=0.2)
    assert [(i.start, i.end) for i in joined] == [(2, 7), (12, 12)]
    assert math.isclose(joined[0].start_s, 0.2) and math.isclose(joined[0].end_s, 0.7)
    assert merge_intervals([], 0.1) == []
    with pytest.raises(ValueError, match="time_s has"):
        true_intervals(t, s[:-1])


def test_scored_intervals_need_an_active_step_or_start_just_after_one():
    t = times(30)
    intervals = true_intervals(t, flags(30, (3, 5), (11, 12), (20, 22), (26, 27)), merge_gap_s=0.0)
    active = flags(30, (0, 9), (15, 18))  # the detector runs on steps 0-9 and 15-18
    # (3, 5) overlaps; (11, 12) starts 0.2 s after step 9; (20, 22) 0.2 s after 18; (26, 27) 0.8 s after 18
    assert [(i.start, i.end) for i in scored_intervals(t, intervals, active, early_s=0.0)] == [(3, 5)]
    assert [(i.start, i.end) for i in scored_intervals(t, intervals, active, early_s=0.2)] == [(3, 5), (11, 12),
                                                                                               (20, 22)]


# -- scoring: matching -------------------------------------------------------------------------------------------
def test_match_counts_true_positives_duplicates_false_positives_and_misses():
    t = times(60)
    # slips at 1.0-1.5 s, 3.0-3.1 s and 5.0-5.2 s
    intervals = true_intervals(t, flags(60, (10, 15), (30, 31), (50, 52)), merge_gap_s=0.0)
    # 12, 14: inside the first (14 is a duplicate); 33: 0.3 s after the second's onset, beyond late_s = 0.25: FP;
    # 40: nowhere: FP; the third: never detected
    r = match_detections(t, intervals, [14, 12, 33, 40], early_s=0.0, late_s=0.25)
    assert (r.intervals, r.detections) == (3, 4)
    assert (r.true_positives, r.duplicates, r.false_positives, r.misses) == (1, 1, 2, 2)
    assert r.matched_steps == [12, None, None] and r.false_positive_steps == [33, 40]
    assert r.latencies_frames == [2] and math.isclose(r.latencies_s[0], 0.2)
    pr = precision_recall_f1(r)
    assert math.isclose(pr.precision, 1 / 3) and math.isclose(pr.recall, 1 / 3) and math.isclose(pr.f1, 1 / 3)
    assert r.true_positives + r.misses == r.intervals
    assert r.true_positives + r.false_positives + r.duplicates == r.detections


def test_match_tolerance_windows_late_after_a_short_slip_and_early_before_the_flag():
    t = times(40)
    intervals = true_intervals(t, flags(40, (10, 10), (30, 35)), merge_gap_s=0.0)  # a one-step slip at 1.0 s
    late = match_detections(t, intervals, [12], early_s=0.0, late_s=0.25)  # 0.2 s after a slip that has ended
    assert late.true_positives == 1 and late.latencies_frames == [2]
    too_late = match_detections(t, intervals, [13], early_s=0.0, late_s=0.25)
    assert too_late.false_positives == 1 and too_late.misses == 2
    early = match_detections(t, intervals, [29], early_s=0.1, late_s=0.25)  # one step before the flag rose
    assert early.true_positives == 1 and early.latencies_frames == [-1] and math.isclose(early.latencies_s[0], -0.1)
    assert match_detections(t, intervals, [29], early_s=0.0).false_positives == 1


def test_match_gives_a_detection_to_the_open_window_that_closes_first():
    t = times(40)
    # windows with late_s = 1.0: [1.0, 2.0] and [1.5, 2.5]; detections at 1.6 and 1.8
    intervals = [Interval(10, 11, 1.0, 1.1), Interval(15, 16, 1.5, 1.6)]
    r = match_detections(t, intervals, [16, 18], early_s=0.0, late_s=1.0)
    assert r.matched_steps == [16, 18] and r.true_positives == 2 and r.latencies_frames == [6, 3]


def test_match_rejects_bad_input_and_handles_nothing():
    t = times(5)
    with pytest.raises(ValueError, match="outside"):
        match_detections(t, [], [7])
    with pytest.raises(ValueError, match=">= 0"):
        match_detections(t, [], [], late_s=-1.0)
    empty = precision_recall_f1(match_detections(t, [], []))
    assert math.isnan(empty.precision) and math.isnan(empty.recall) and math.isnan(empty.f1)
    only_fp = precision_recall_f1(match_detections(t, [], [2]))
    assert only_fp.precision == 0.0 and math.isnan(only_fp.recall) and only_fp.f1 == 0.0
    only_miss = precision_recall_f1(match_detections(t, [Interval(1, 2, 0.1, 0.2)], []))
    assert math.isnan(only_miss.precision) and only_miss.recall == 0.0 and only_miss.f1 == 0.0


def test_merged_results_sum_counts_and_pool_latencies():
    a = MatchResult(intervals=2, detections=2, true_positives=1, false_positives=1, misses=1,
                    latencies_s=[0.1], latencies_frames=[6])
    b = MatchResult(intervals=1, detections=1, true_positives=1, latencies_s=[0.3], latencies_frames=[18])
    m = MatchResult.merged([a, b])
    assert (m.intervals, m.detections, m.true_positives, m.false_positives, m.misses) == (3, 3, 2, 1, 1)
    assert m.latencies_frames == [6, 18]


def test_latency_stats_median_and_90th_percentile():
    assert latency_stats([10.0, 20.0, 30.0, 40.0, 50.0]) == (30.0, 46.0)
    assert all(math.isnan(v) for v in latency_stats([]))


def test_score_touch_latency_false_and_missed():
    t = times(20)
    touching = flags(20, (5, 19))
    ok = score_touch(t, touching, 8)
    assert ok.contact_step == 5 and ok.latency_frames == 3 and math.isclose(ok.latency_s, 0.3)
    assert not ok.false_touch and not ok.missed
    false = score_touch(t, touching, 3)
    assert false.false_touch and math.isnan(false.latency_s) and false.latency_frames is None
    missed = score_touch(t, touching, None)
    assert missed.missed and not missed.false_touch
    never = score_touch(t, [False] * 20, 4)
    assert never.false_touch and never.contact_step is None
    assert score_touch(t, touching, 9, contact_step=7).latency_frames == 2


def _record(n: int, slipping: list[list[tuple[int, int]]], touching: list[list[tuple[int, int]]],
            active: tuple[int, int], ctrl_slips: list, touch_steps: list, plugin: dict | None = None) -> dict:
    """A detection-episode record of ``n`` steps at DT (the shape detection_episode writes)."""
    state = [0] * n
    for k in range(active[0], active[1] + 1):
        state[k] = 4
    rec = {
        "env_id": "synthetic", "seed": 0, "point": "default", "steps": n, "control_dt": DT, "success": True,
        "tau_d_ini": 0.01, "env_kwargs": {}, "slip_min_duration_s": 0.0, "slip_speed_threshold_m_s": 1e-3,
        "series": {"time_s": times(n), "state": state, "slipping_runs": slipping, "touching_runs": touching},
        "controller": {"slip_count": len(ctrl_slips), "touch_steps": touch_steps, "slip_steps": ctrl_slips},
        "plugins": {},
    }
    if plugin is not None:
        rec["plugins"]["other"] = plugin
    return rec


def test_score_episode_per_grasp_and_per_finger():
    # left slips 10-12, right 11-14 and 30-31; the detector runs 5-40; the controller fires (right) at 13, (left) at
    # 31 and (both) at 36; touch: contact left 3, right 4, detected at 4 and 6
    rec = _record(50, [[(10, 12)], [(11, 14), (30, 31)]], [[(3, 49)], [(4, 49)]], (5, 40),
                  [[13, [False, True]], [31, [True, False]], [36, [True, True]]], [4, 6])
    s = score_episode(rec, detector_traces(rec)["paper"], late_s=0.25, merge_gap_s=0.0)
    g = s["grasp"]  # per grasp: slips 10-14 and 30-31; detections 13, 31, 36
    assert (g.intervals, g.true_positives, g.false_positives, g.misses) == (2, 2, 1, 0)
    assert g.latencies_frames == [3, 1]
    left, right = s["fingers"]
    assert (left.intervals, left.true_positives, left.false_positives, left.misses) == (1, 0, 2, 1)  # 31, 36: FP
    assert (right.intervals, right.true_positives, right.false_positives, right.misses) == (2, 1, 1, 1)
    assert [t.latency_frames for t in s["touch"]] == [1, 2]
    assert s["grasp_touch"].latency_frames == 2  # both touching at 4, both detected at 6
    assert math.isclose(s["slipping_time_active_s"], 0.7)  # steps 10-14 and 30-31 slipping while active


def test_the_change_ratio_is_split_into_slipping_and_holding_manipulate_frames():
    # the detector runs 5-40; the left finger slips 10-12, the right 30-31; left ratios rise over the steps, the right
    # sensor has no ratio before its reference (None) and a spike at 45, outside MANIPULATE
    rec = _record(50, [[(10, 12)], [(30, 31)]], [[(3, 49)], [(4, 49)]], (5, 40), [], [4, 6])
    left = [k / 100.0 for k in range(50)]
    right = [None] * 5 + [0.0] * 45
    right[45] = 0.9
    right[11] = 0.5  # the larger sensor's counts
    rec["series"]["ratio"] = [left, right]
    slipping, holding = frame_ratios(rec)
    assert slipping.tolist() == [0.10, 0.5, 0.12, 0.30, 0.31]
    assert holding.size == 36 - 5 and holding.max() == 0.40
    row = ratio_spread([rec, {**rec, "point": "tau_d_ini=0.02"}])  # sweep points are not pooled in
    assert len(row) == 1 and (row[0]["episodes"], row[0]["slipping_frames"]) == (1, 5)
    assert row[0]["slipping_max"] == 0.5 and row[0]["holding_max"] == 0.40
    assert "| synthetic | 1 | 5 | 0.500 / " in "\n".join(ratio_markdown(row))


def test_plugin_traces_and_the_replica_check():
    fire_runs = [[[13, 15]], []]
    rec = _record(20, [[], [(11, 14)]], [[(3, 19)], [(3, 19)]], (5, 18), [[13, [True, False]]], [4, 4],
                  plugin={"detects_touch": False, "touch_steps": [None, None], "fire_runs": fire_runs})
    traces = detector_traces(rec)
    assert set(traces) == {"paper", "other"} and traces["other"].touch_steps is None
    assert [k for k, f in enumerate(traces["other"].fires[0]) if f] == [13, 14, 15]
    assert replica_agrees(rec) is None  # no "paper" plug-in in this record
    rec["plugins"]["paper"] = {"detects_touch": True, "touch_steps": [4, 4], "fire_runs": [[[13, 13]], []]}
    assert replica_agrees(rec) is True
    rec["plugins"]["paper"]["fire_runs"] = [[[14, 14]], []]
    assert replica_agrees(rec) is False


# -- the optical-flow detector -----------------------------------------------------------------------------------
def _texture(seed: int = 0, h: int = 240, w: int = 400) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w)).astype(np.float32), (0, 0), 3.0)
    base = (base - base.min()) / (base.max() - base.min()) * 180 + 40
    return np.repeat(base[:, :, None], 3, axis=2)


def _noisy(img: np.ndarray, rng: np.random.Generator, std: float = 7.0) -> np.ndarray:
    return np.clip(np.rint(img + rng.normal(0.0, std, img.shape)), 0, 255).astype(np.uint8)


def test_flow_detector_fires_on_a_shifted_texture():
    tex, rng = _texture(), np.random.default_rng(1)
    det = OpticalFlowDetector(_noisy(tex[:, :320], rng))
    fires = []
    for k in range(1, 8):  # the texture slides 1 px per frame at 320 px = 0.5 px/frame at the 160-px analysis
        fires.append(det.update(_noisy(tex[:, k:k + 320], rng)))
    assert fires[0] is False  # two frames in a row above the threshold are needed
    assert all(fires[1:])
    assert 0.35 < det.ratio < 0.65 and det.flow_px_per_frame[0] < 0  # content moving left


def test_flow_detector_stays_quiet_on_a_static_noisy_texture_and_on_pure_noise():
    tex, rng = _texture(2)[:, :320], np.random.default_rng(3)
    det = OpticalFlowDetector(_noisy(tex, rng))
    assert not any(det.update(_noisy(tex, rng)) for _ in range(30))
    assert det.ratio < 0.05
    flat = np.full((240, 320, 3), 120.0)
    quiet = OpticalFlowDetector(_noisy(flat, rng))
    assert not any(quiet.update(_noisy(flat, rng)) for _ in range(10))
    assert quiet.ratio == 0.0  # no textured region to measure on


def test_flow_detector_protocol_and_validation():
    ref = np.zeros((48, 64, 3), np.uint8)
    det = OpticalFlowDetector.plugin(ref, 0.07, 0.01)  # the controller's tau_d is not its unit
    assert det.tau_d == pytest.approx(0.15) and not det.follows_gain and not det.detects_touch
    det.tau_d = 0.3
    assert det.tau_d == 0.3
    det.reset(np.zeros((48, 64, 3), np.float32))
    with pytest.raises(ValueError, match="expected"):
        det.update(np.zeros((10, 10, 3), np.uint8))
    for bad in ({"analysis_width": 4}, {"consecutive_frames": 0}, {"min_gradient": -1.0}):
        with pytest.raises(ValueError):
            OpticalFlowDetector(ref, **bad)
    with pytest.raises(ValueError, match="tau_d"):
        det.tau_d = float("nan")


# -- plug-ins alongside the controller (no simulator) ------------------------------------------------------------
class FakeWorld:
    """Noisy 48x64 DIGIT images: a textured disc appears when the gripper has closed to a sensor's touch width and
    slides by ``slip_px`` per frame while ``slipping``."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)
        self.width, self.ee, self.shift, self.slipping = 0.032, np.zeros(3), 0.0, False
        self._tex = _texture(5, 48, 200)[:, :, 0]
        self._yy, self._xx = np.mgrid[0:48, 0:64]

    def image(self, sensor: int) -> np.ndarray:
        img = np.full((48, 64), 110.0)
        if self.width <= (0.030, 0.0295)[sensor]:
            disc = (self._yy - 24) ** 2 + (self._xx - 32 - self.shift) ** 2 <= 12 ** 2
            s = int(self.shift)
            img[disc] = self._tex[:, 60 - s:124 - s][disc]
        img = np.repeat(img[:, :, None], 3, axis=2)
        return np.clip(np.rint(img + self.rng.normal(0, 7, img.shape)), 0, 255).astype(np.uint8)

    def obs(self) -> dict:
        return {"tactile_left": self.image(0), "tactile_right": self.image(1),
                "gripper_width": np.array([self.width], np.float32), "ee_position": self.ee.astype(np.float32)}

    def apply(self, action: np.ndarray) -> None:
        self.ee = self.ee + action[:3] * 0.001
        self.width = max(0.0, self.width + float(action[3]) * 0.0005)
        if self.slipping:
            self.shift += 1.0


def _drive(specs: list[DetectorSpec], steps: int = 300) -> tuple[PaperController, DetectorMirror, list]:
    """The controller on the fake world with ``specs`` alongside; also the state that read each frame."""
    ctrl = PaperController(control_dt=1 / 60, max_ee_step_m=0.001, max_width_step_m=0.0005,
                           motion_direction=(0, 0, 1), motion_speed_m_s=0.01, noise_frames=5, reference_frames=3,
                           settle_frames=0)
    mirror, world, read_by = DetectorMirror(ctrl, specs), FakeWorld(), []
    for _ in range(steps):
        obs = world.obs()
        state, n = ctrl.state, len(ctrl.state_log)
        read_by.append(state)
        action, _ = ctrl.predict(obs)
        mirror.observe(obs, state, n)
        world.slipping = ctrl.state is ControllerState.MANIPULATE and ctrl.slip_count < 2 and ctrl.step_index % 40 > 20
        world.apply(action)
    return ctrl, mirror, read_by


def both_sensors(fn):
    fn.streams = True
    return fn


@both_sensors
def _always_left(frames):
    return (True, False)


def test_the_paper_replica_reproduces_the_controller_and_plugins_see_its_frames(monkeypatch):
    import sys
    import types

    module = types.ModuleType("_vt_gym_test_plugins")
    module.always_left = _always_left
    monkeypatch.setitem(sys.modules, "_vt_gym_test_plugins", module)
    specs = [resolve_detector("paper"), resolve_detector("flow"), resolve_detector("_vt_gym_test_plugins:always_left")]
    ctrl, mirror, read_by = _drive(specs)
    assert ctrl.slip_count >= 1 and None not in ctrl.touch_steps
    replica, flow, stream = mirror.records()
    assert replica.touch_steps == ctrl.touch_steps
    for i in range(2):
        assert replica.fire_steps[i] == [k for k, fired in ctrl.slip_log if fired[i]]
    assert flow.touch_steps == [None, None] and not flow.detects_touch  # slip frames only
    assert any(flow.fire_steps)
    manipulate = [k for k, s in enumerate(read_by) if s is ControllerState.MANIPULATE]
    assert stream.fire_steps[0] == manipulate and stream.fire_steps[1] == []
    assert stream.touch_steps[0] is not None and stream.touch_steps[1] is None
    assert len(replica.signal[0]) == mirror.step == ctrl.step_index


def test_the_controller_hooks_are_read_only():
    ctrl_a, _, _ = _drive([resolve_detector("paper")])
    ctrl_b, _, _ = _drive([])
    assert ctrl_a.state_log == ctrl_b.state_log and ctrl_a.slip_log == ctrl_b.slip_log
    assert len(ctrl_a.references) == 2 and not ctrl_a.references[0].flags.writeable


def test_resolve_detector_errors():
    with pytest.raises(ValueError, match="unknown detector"):
        resolve_detector("optical")
    with pytest.raises(ValueError, match="cannot import"):
        resolve_detector("no_such_module_xyz:f")


# -- the sweep's parsing -----------------------------------------------------------------------------------------
def test_parse_sweep_and_points():
    assert parse_sweep(None) == DEFAULT_SWEEP and parse_sweep(["none"]) == {}
    sweep = parse_sweep(["tau_d_ini=0.005,0.01,noise=14", "resolution=160x120"])
    assert sweep == {"tau_d_ini": (0.005, 0.01), "noise": (14.0,), "resolution": ((160, 120),)}
    defaults = {"tau_d_ini": 0.01, "noise": 7.0, "resolution": (320, 240)}
    points = sweep_points(sweep, defaults)
    assert [p.label for p in points] == ["tau_d_ini=0.005", "noise=14", "resolution=160x120"]  # 0.01 is the default
    assert points[0].controller_kwargs == {"tau_d_ini": 0.005}
    assert points[2].env_kwargs == {"tactile_width": 160, "tactile_height": 120}
    for bad in (["speed=1"], ["0.1"], ["resolution=12"], ["noise="]):
        with pytest.raises(ValueError, match="--sweep"):
            parse_sweep(bad)
    with pytest.raises(ValueError, match="outside"):
        sweep_points({"tau_d_ini": (2.0,)}, defaults)


# -- end to end --------------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_detection_report_end_to_end(tmp_path, capsys):
    out = tmp_path / "report"
    # small DIGIT images: the report's plumbing end to end (the committed report is at 320x240)
    argv = ["detection-report", "--tasks", "UnplugSmoothConnector", "--seeds", "0", "--sweep", "tau_d_ini=0.02",
            "--workers", "0", "--out", str(out), "--set", "tactile_width=64", "--set", "tactile_height=48"]
    assert main(argv) == 0
    assert "| UnplugSmoothConnector | paper |" in capsys.readouterr().out
    for name in ("episodes.jsonl", "scores.csv", "ratios.csv", "report.md", "config.json",
                 "plots/timeline_UnplugSmoothConnector.png", "plots/sweep_precision_recall.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert [r["point"] for r in records] == ["default", "tau_d_ini=0.02"]
    for r in records:
        assert r["success"] and replica_agrees(r) is True
        assert len(r["series"]["time_s"]) == len(r["series"]["state"]) == r["steps"]
        assert r["controller"]["slip_count"] == len(r["controller"]["slip_steps"]) >= 1
    rows = list(csv.DictReader((out / "scores.csv").open()))
    main_rows = [r for r in rows if r["env_id"] == "vt_gym/UnplugSmoothConnector-v0"]
    assert {r["detector"] for r in main_rows} == {"paper", "flow"}
    for r in rows:
        tp, fp, fn, dup = (int(r[k]) for k in ("tp", "fp", "misses", "duplicates"))
        assert tp + fn == int(r["true_slips"]) <= int(r["true_slips_all"])
        assert tp + fp + dup == int(r["detections"])
        for key in ("precision", "recall", "f1"):
            assert r[key] == "" or 0.0 <= float(r[key]) <= 1.0
    paper = next(r for r in main_rows if r["detector"] == "paper")
    assert int(paper["detections"]) == records[0]["controller"]["slip_count"]  # one detection per reaction
    assert int(paper["touch_fingers"]) == 2 and float(paper["replica_agrees"]) == 1.0
    assert {r["point"] for r in rows} == {"default", "tau_d_ini=0.02"}
    (ratio,) = csv.DictReader((out / "ratios.csv").open())  # the default point only
    assert ratio["env_id"] == "vt_gym/UnplugSmoothConnector-v0" and int(ratio["holding_frames"]) > 0
    assert 0.0 <= float(ratio["holding_max"]) <= 1.0
    with pytest.raises(SystemExit) as exc:  # an existing report is never overwritten without --force
        main(argv)
    assert exc.value.code == 2
    assert "exists and is not empty" in capsys.readouterr().err
