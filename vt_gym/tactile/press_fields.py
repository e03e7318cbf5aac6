"""Indentation fields of simple presses on the optics' sample grid: a ball, a flat punch with rounded edges and a
ridged plug face.

They are what the geometry layer hands the optics for these contacts (the overlap of the object with the gel,
clipped to the gel's thickness), written as closed formulas so that the optics can be measured and calibrated on
known contacts without a physics scene: the ball-press fit of :mod:`vt_gym.tactile.calibration`, the saturation and
ridge-contrast measurements of ``docs/digit.md`` and the optics tests. NumPy only (docs/digit/tacto_frames.py
loads this file into TACTO's environment to give TACTO the same contacts). Every function takes the gel points
``x, y`` (metres, 2-D arrays: ``np.meshgrid(grid.xs_m, grid.ys_m)`` for the optics' sample grid).
"""

from __future__ import annotations

import numpy as np

GEL_THICKNESS_M = 0.003  # DigitConfig.gel_thickness_m's default


def _indent(surface_m: np.ndarray, depth_m: float, gel_thickness_m: float) -> np.ndarray:
    """Overlap of a surface (height above its lowest point) pressed ``depth_m`` into the gel, clipped to the gel."""
    return np.clip(depth_m - surface_m, 0.0, gel_thickness_m).astype(np.float32)


def ball(x: np.ndarray, y: np.ndarray, radius_m: float, depth_m: float, centre_m: tuple[float, float] = (0.0, 0.0),
         gel_thickness_m: float = GEL_THICKNESS_M) -> np.ndarray:
    """A ball of ``radius_m`` pressed ``depth_m`` into the gel at gel point ``centre_m``: a spherical cap."""
    r2 = (x - centre_m[0]) ** 2 + (y - centre_m[1]) ** 2
    surface = radius_m - np.sqrt(np.maximum(radius_m**2 - r2, 0.0))
    surface = np.where(r2 < radius_m**2, surface, np.inf)
    return _indent(surface, depth_m, gel_thickness_m)


def _rounded_rectangle(x: np.ndarray, y: np.ndarray, half_x_m: float, half_y_m: float,
                       edge_radius_m: float) -> np.ndarray:
    """Height of a flat face of half sizes (half_x, half_y) whose edges are rounded with ``edge_radius_m``."""
    outside = np.hypot(np.maximum(np.abs(x) - half_x_m, 0.0), np.maximum(np.abs(y) - half_y_m, 0.0))
    rise = edge_radius_m - np.sqrt(np.maximum(edge_radius_m**2 - outside**2, 0.0))
    return np.where(outside < edge_radius_m, rise, np.inf)


def flat_punch(x: np.ndarray, y: np.ndarray, depth_m: float, half_size_m: tuple[float, float] = (0.006, 0.005),
               edge_radius_m: float = 0.001, gel_thickness_m: float = GEL_THICKNESS_M) -> np.ndarray:
    """A flat rectangular face (half sizes ``half_size_m``, edges rounded with ``edge_radius_m``) pressed
    ``depth_m`` into the gel at its centre: the rough and smooth connectors' faces, a box."""
    return _indent(_rounded_rectangle(x, y, *half_size_m, edge_radius_m), depth_m, gel_thickness_m)


def ridged_plug(x: np.ndarray, y: np.ndarray, depth_m: float, pitch_m: float = 0.002,
                ridge_height_m: float = 0.0004, half_size_m: tuple[float, float] = (0.006, 0.005),
                edge_radius_m: float = 0.001, gel_thickness_m: float = GEL_THICKNESS_M) -> np.ndarray:
    """The flat punch with ridges along y of ``pitch_m`` standing ``ridge_height_m`` proud (a raised cosine):
    pressed less than the ridge height only the crests touch; deeper, the grooves fill in."""
    grooves = 0.5 * ridge_height_m * (1.0 - np.cos(2.0 * np.pi * x / pitch_m))
    return _indent(_rounded_rectangle(x, y, *half_size_m, edge_radius_m) + grooves, depth_m, gel_thickness_m)
