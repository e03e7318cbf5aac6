"""``vt-gym sweep``: one parameter varied at a time, real baseline episodes at every value, a table and a plot;
resumable, and never writing into a folder that holds anything else."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from support import SMALL_TACTILE

from vt_gym.cli import main
from vt_gym.evaluation.runner import evaluate
from vt_gym.evaluation.sweep import SweepPoint, parse_points, sweep

GLASS = "vt_gym/LiftGlass-v0"


def test_points_are_factors_or_values_and_bad_ones_are_named():
    points = parse_points(["friction=0.7,1.3"], ["tactile_noise_std=3"])
    assert points == [SweepPoint("friction", 0.7, True), SweepPoint("friction", 1.3, True),
                      SweepPoint("tactile_noise_std", 3.0, False)]
    assert [p.label for p in points] == ["friction=x0.7", "friction=x1.3", "tactile_noise_std=3"]
    for bad in (["friction"], ["friction=a,b"], ["=0.7"], ["friction=nan"]):
        with pytest.raises(ValueError, match="expected name=v1,v2"):
            parse_points(bad)
    with pytest.raises(ValueError, match="factors must be > 0"):
        parse_points(["friction=0,1"])
    with pytest.raises(ValueError, match="nothing to vary"):
        parse_points()


@pytest.mark.episode
def test_sweep_runs_every_point_resumes_and_refuses_other_folders(tmp_path: Path):
    out = tmp_path / "sweep"  # small DIGIT images: the sweep's bookkeeping, not the image
    points = parse_points(["friction=0.7,1.0"])
    first = sweep([GLASS], points, seeds=[100], workers=0, out_dir=out, progress=False,
                  env_kwargs=SMALL_TACTILE)
    assert len(first.ran) == 2
    with (out / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["setting"], float(r["value"])) for r in rows] == [("x0.7", pytest.approx(0.35)), ("x1", 0.5)]
    assert all(r["success_rate"] == "1.0" and r["damage_rate"] == "0.0" for r in rows)
    assert (out / "sweep.md").is_file() and (out / "sweep.png").stat().st_size > 0
    # x1.0 is the task as it is: the same episode as a plain evaluation of that seed (the csv keeps 6 digits)
    plain = evaluate("baseline", [GLASS], seeds=[100], workers=0, out_dir=tmp_path / "plain", make_plots=False,
                     progress=False, env_kwargs=SMALL_TACTILE)
    assert float(rows[1]["duration_s_mean"]) == pytest.approx(plain.summary[0]["duration_s_mean"], rel=1e-5)
    again = sweep([GLASS], points, seeds=[100], workers=0, out_dir=out, progress=False,
                  env_kwargs=SMALL_TACTILE)
    assert again.ran == [] and again.rows == first.rows
    with pytest.raises(FileExistsError, match="holds another sweep"):
        sweep([GLASS], parse_points(["friction=0.5"]), seeds=[100], workers=0, out_dir=out, progress=False,
              env_kwargs=SMALL_TACTILE)
    with pytest.raises(FileExistsError, match="holds something else"):
        sweep([GLASS], points, seeds=[100], workers=0, out_dir=tmp_path / "plain", progress=False,
              env_kwargs=SMALL_TACTILE)


def test_an_unknown_parameter_is_refused_before_anything_is_written(tmp_path: Path, capsys):
    out = tmp_path / "never"
    argv = ["sweep", "--tasks", "LiftGlass", "--vary", "frictio=0.7", "--workers", "0", "--out", str(out)]
    with pytest.raises(SystemExit):
        main(argv)
    assert "unknown parameter 'frictio'" in capsys.readouterr().err and not out.exists()
    with pytest.raises(SystemExit):  # an absolute value outside the parameter's range, likewise
        main(["sweep", "--tasks", "LiftGlass", "--values", "friction=-1", "--workers", "0", "--out", str(out)])
    assert "friction" in capsys.readouterr().err and not out.exists()
