"""``vt-gym bench contact``'s pieces: the per-frame record of a closing, its figures, the pressed sphere, the law, the
merging of labelled configurations and the docs table (the committed block is checked by tests/test_docs.py)."""

from __future__ import annotations

import math

import cv2
import gymnasium as gym
import numpy as np
import pytest
from support import SMALL_TACTILE

import vt_gym
from vt_gym.bench.contact_bench import (
    ClosingTrace,
    closing_figures,
    contact_radius_m,
    depth_at_force,
    law_depth_m,
    measure_configuration,
    merge_configuration,
    press_sphere,
    press_task_kwargs,
    record_closing,
    saturated_fraction,
    single_object_tasks,
)
from vt_gym.cli import build_parser
from vt_gym.reporting.contact_tables import contact_markdown, sphere_table

SMOOTH = "vt_gym/UnplugSmoothConnector-v0"


def test_the_objects_are_every_single_object_task_without_the_bunch():
    tasks = single_object_tasks()
    assert sorted(tasks) == sorted(i for i in vt_gym.ENV_IDS if i != "vt_gym/PickGrapeFromBunch-v0")
    assert tasks[0].startswith("vt_gym/Unplug")


def test_saturated_pixels_are_those_with_a_channel_at_0_or_255():
    rgb = np.full((4, 5, 3), 128, np.uint8)
    rgb[0, 0, 2] = 255
    rgb[1, 1] = (0, 10, 10)
    rgb[2, 2] = (254, 1, 128)  # near the limits, not at them
    assert saturated_fraction(rgb) == pytest.approx(2 / 20)


def test_depth_at_force_interpolates_at_the_first_crossing():
    force = np.array([0.0, 0.5, 1.5, 3.0, 2.0, 5.0])
    depth = np.array([0.0, 1.0, 2.0, 4.0, 4.0, 6.0])
    assert depth_at_force(force, depth, 1.0) == pytest.approx(1.5)
    assert depth_at_force(force, depth, 3.0) == pytest.approx(4.0)
    assert depth_at_force(force, depth, 6.0) is None


def test_the_law_indentation_gives_back_its_force():
    d = law_depth_m(2.0, 0.01, 5e5, 0.003, 0.5)
    assert math.pi * 0.01 * (5e5 / 0.75) * d**2 / 0.003 == pytest.approx(2.0)


def test_the_contact_radius_of_a_blurred_paraboloid_is_its_radius():
    pixel, sigma, a = 2e-5, 3e-4, 2.5e-3
    rows, cols = np.indices((300, 400))
    r2 = ((cols - 200) * pixel) ** 2 + ((rows - 150) * pixel) ** 2
    depth = np.clip(4e-4 * (1 - r2 / a**2), 0, None).astype(np.float32)
    blurred = cv2.GaussianBlur(depth, (0, 0), sigmaX=sigma / pixel, sigmaY=sigma / pixel)
    assert contact_radius_m(blurred, (pixel, pixel), sigma) == pytest.approx(a, rel=0.02)
    assert contact_radius_m(np.zeros((4, 4)), (pixel, pixel), sigma) == 0.0


def test_a_short_closing_records_every_frame_and_its_figures():
    env = gym.make(SMOOTH, **SMALL_TACTILE)
    try:
        trace = record_closing(env, 0, max_frames=20)
    finally:
        env.close()
    arrays = trace.arrays()
    assert trace.stop.startswith("horizon") and len(trace.force_n) == 20
    for name in ("force_n", "max_depth_m", "volume_m3", "saturated", "ratio"):
        assert arrays[name].shape == (20, 2), name
    assert arrays["width_m"].shape == (20,)
    # noise calibration, gripper open: no force, no imprint, no touch, a background frame with no clipped pixel
    figures = closing_figures(trace)
    assert figures["touch_step"] == [None, None] and figures["first_force_step"] == [None, None]
    assert figures["imprint_minus_force_s"] == [None, None]
    assert figures["saturation"]["reached_target"] is False
    assert figures["saturation"]["no_contact_fraction"] == [0.0, 0.0]


def test_the_figures_of_a_made_up_closing():
    trace = ClosingTrace(env_id="x", control_dt=0.5)
    forces = [(0, 0), (0, 0), (1, 2), (2, 4), (4, 8), (8, 8)]
    depths = [(0, 0), (1e-4, 0), (2e-4, 1e-4), (3e-4, 2e-4), (5e-4, 4e-4), (9e-4, 4e-4)]
    trace.force_n, trace.max_depth_m = forces, depths
    trace.volume_m3 = [(0.0, 0.0)] * 6
    trace.saturated = [(0.0, 0.0)] * 5 + [(0.25, 0.5)]
    trace.ratio, trace.width_m, trace.touch_steps = [(0.0, 0.0)] * 6, [0.0] * 6, (2, 3)
    f = closing_figures(trace, grip_target_n=8.0, levels_n=(1.0, 2.0, 8.0))
    assert f["touch_force_n"] == [1.0, 4.0]
    assert f["first_imprint_step"] == [1, 2] and f["first_force_step"] == [2, 2]
    assert f["imprint_minus_force_steps"] == [-1, 0] and f["imprint_minus_force_s"] == [-0.5, 0.0]
    # at 1 N the left pad is at frame 2 (2e-4), the right halfway between frames 1 and 2 (0.5e-4)
    assert [m["ratio_left_right"] for m in f["equal_force"]] == pytest.approx([4.0, 3.0, 9 / 4])
    assert f["curve"]["frame"] == [0, 3, 5] and f["curve"]["force_n"][-1] == [8.0, 8.0]
    assert f["saturation"] == {"frame": 5, "grip_n": 8.0, "reached_target": True, "fraction": [0.25, 0.5],
                               "no_contact_fraction": [0.0, 0.0]}


def test_a_pressed_sphere_is_felt_with_its_force_and_seen_in_the_left_digit():
    env = gym.make("vt_gym/LiftGlass-v0", **SMALL_TACTILE)
    try:
        sphere = press_sphere(env, 0, forces_n=(2.0,), settle_steps=12, average_steps=4)
    finally:
        env.close()
    (row,) = sphere["rows"]
    assert row["force_n"] == pytest.approx(2.0, rel=0.05)
    assert row["max_depth_m"] > 0 and row["radius_m"] > 0
    # the 10 mm sphere on the domed gel (R 0.1 m, the default): two paraboloids, 1 / R = 1 / 0.01 + 1 / 0.1
    pressed_radius = 1.0 / (1.0 / 0.01 + 1.0 / 0.1)
    assert row["law_depth_m"] == pytest.approx(law_depth_m(row["force_n"], pressed_radius, 5e5, 0.003))
    assert row["law_radius_m"] == pytest.approx(math.sqrt(2 * pressed_radius * row["law_depth_m"]))
    assert row["depth_ratio"] == pytest.approx(row["max_depth_m"] / row["law_depth_m"])


def test_a_label_replaces_its_configuration_in_place_or_is_appended():
    rows = [{"label": "shipped", "v": 1}, {"label": "new", "v": 2}]
    assert merge_configuration(rows, {"label": "shipped", "v": 3}) == [{"label": "shipped", "v": 3}, rows[1]]
    assert merge_configuration(rows, {"label": "other", "v": 4})[-1] == {"label": "other", "v": 4}
    assert merge_configuration([], {"label": "a"}) == [{"label": "a"}]


def test_the_table_has_a_row_per_object_and_configuration():
    configuration = measure_configuration("tiny", [SMOOTH], 0, SMALL_TACTILE, press_task=None, max_frames=5)
    text = contact_markdown({"rows": [configuration, {**configuration, "label": "again"}]})
    assert text.count("| UnplugSmoothConnector | tiny |") == 1
    assert text.count("| UnplugSmoothConnector | again |") == 1
    assert "tactile_width=64" in text


def test_the_sphere_is_pressed_without_another_objects_parameters():
    """A rough-connector parameter configures no sphere press: it is left out there, and the table says the press
    is another configuration's instead of repeating its rows."""
    kwargs = {"gel_model": "elastic_layer", "ridges_collide": True, "tactile_noise_std": 3.0}
    assert press_task_kwargs("vt_gym/LiftGlass-v0", kwargs) == {"gel_model": "elastic_layer",
                                                                "tactile_noise_std": 3.0}
    row = {"push_n": 1.0, "force_n": 1.0, "max_depth_m": 4e-4, "law_depth_m": 4e-4, "depth_ratio": 1.0,
           "radius_m": 2.7e-3, "law_radius_m": 2.7e-3, "radius_ratio": 1.0, "saturated_fraction": 0.0}
    sphere = {"env_id": "vt_gym/LiftGlass-v0", "sphere_radius_m": 0.01, "young_modulus_pa": 5e5, "poisson_ratio": 0.5,
              "effective_modulus_pa": 6.67e5, "gel_thickness_m": 3e-3, "rows": [row],
              "env_kwargs": {"gel_model": "elastic_layer"}}
    base = {"env_kwargs": {"gel_model": "elastic_layer"}, "sphere": sphere}
    ridged = {"env_kwargs": {"gel_model": "elastic_layer", "ridges_collide": True}, "sphere": sphere}
    text = sphere_table({"rows": [{**base, "label": "elastic"}, {**ridged, "label": "ridged"}]})
    assert text.count("| 1 | elastic |") == 1 and "| 1 | ridged |" not in text
    assert "- ridged: the same press as elastic" in text


def test_the_cli_takes_the_configuration_to_measure():
    args = build_parser().parse_args(["bench", "contact", "--env-kwarg", "tactile_noise_std=3", "--env-kwarg",
                                      "gel_friction=0.5", "--label", "quiet", "--seed", "2"])
    assert (args.what, args.label, args.seed) == ("contact", "quiet", 2)
    assert args.env_kwarg == ["tactile_noise_std=3", "gel_friction=0.5"]


@pytest.mark.episode
def test_closing_on_the_egg_reaches_the_grip_and_both_fingers_touch():
    env = gym.make("vt_gym/LiftEgg-v0", **SMALL_TACTILE)
    try:
        f = closing_figures(record_closing(env, 0))
    finally:
        env.close()
    assert f["stop"] == "both pads at 8 N"
    assert all(s is not None for s in f["touch_step"]) and all(v > 0 for v in f["touch_force_n"])
    assert f["saturation"]["reached_target"] and abs(f["saturation"]["grip_n"] - 8.0) < 0.2
    assert all(m["ratio_left_right"] is not None for m in f["equal_force"])
