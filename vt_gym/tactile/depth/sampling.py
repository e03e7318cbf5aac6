"""Where the gel is sampled: the fine sample grid and the ray start height that every depth source shares."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.depth.height_field import FineGrid


@dataclass(frozen=True, eq=False)
class GelSamples:
    """The fine sample grid of the gel (sample centres, pitch) and the grids the height fields are stored on."""

    config: DigitConfig
    xs_m: np.ndarray  # sample centres along gel x (columns)
    ys_m: np.ndarray  # sample centres along gel y (rows)
    z_from_m: float  # rays and entry heights start here, just behind the gel's back face
    pitch_x_m: float
    pitch_y_m: float
    bin_m: float  # bin size of the hull rasteriser
    half_extent_m: tuple[float, float]  # half width and half height of the sensing area
    fine: FineGrid  # supersampling grid of shape height fields
    points: FineGrid  # one point per sample: ray height fields

    @classmethod
    def of(cls, grid: ImageGrid, config: DigitConfig) -> GelSamples:
        pitch_x_m, pitch_y_m = grid.step_u * grid.px_x_m, grid.step_v * grid.px_y_m
        xs, ys = grid.xs_m, grid.ys_m
        return cls(
            config=config, xs_m=xs, ys_m=ys, z_from_m=-1.02 * config.gel_thickness_m,
            pitch_x_m=pitch_x_m, pitch_y_m=pitch_y_m, bin_m=min(pitch_x_m, pitch_y_m),
            half_extent_m=(config.sensing_width_m / 2, config.sensing_height_m / 2),
            fine=FineGrid.of(xs, ys, max(1, int(config.supersample))), points=FineGrid.of(xs, ys, 1),
        )
