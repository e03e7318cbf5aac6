"""The elastic-layer gel law (vt_gym.sim.gel_law) against its closed forms (Johnson 1985, Sec. 5.9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vt_gym.sim.gel_law import ElasticLayer


def test_plane_strain_modulus_and_foundation_stiffness():
    layer = ElasticLayer(5.0e5, 0.5, 3.0e-3)
    assert layer.plane_strain_modulus_pa == pytest.approx(5.0e5 / 0.75)
    assert layer.stiffness_per_area_pa_m == pytest.approx(5.0e5 / 0.75 / 3.0e-3)


def test_flat_indentation_force_is_pressure_times_area():
    layer = ElasticLayer()
    cell = 0.4e-3 * 0.4e-3
    depth = np.full((40, 30), 1.0e-4)
    assert layer.force_n(depth, cell) == pytest.approx(layer.stiffness_per_area_pa_m * 1.0e-4 * 40 * 30 * cell)


def test_indentation_is_clipped_to_the_layer():
    layer = ElasticLayer(thickness_m=3.0e-3)
    assert layer.force_n(np.array([-1.0e-3, 5.0e-3]), 1.0) == pytest.approx(layer.stiffness_per_area_pa_m * 3.0e-3)


@pytest.mark.parametrize("force_n", [0.1, 1.0, 10.0])
def test_sphere_closed_forms_invert_each_other(force_n):
    layer, radius = ElasticLayer(), 0.01
    d = layer.sphere_indentation_m(radius, force_n)
    assert layer.sphere_force_n(radius, d) == pytest.approx(force_n)
    assert layer.sphere_contact_radius_m(radius, d) == pytest.approx(math.sqrt(2 * radius * d))


@pytest.mark.parametrize("depth_m", [1.0e-4, 5.0e-4, 1.5e-3])
def test_sampled_sphere_cap_integrates_to_the_closed_form(depth_m):
    """The paraboloid d - r^2 / 2R sampled on a fine grid sums (p dA) to pi R E* d^2 / t within 1 %."""
    layer, radius, pitch = ElasticLayer(), 0.01, 2.0e-5
    a = layer.sphere_contact_radius_m(radius, depth_m)
    xs = np.arange(-a - pitch, a + pitch, pitch)
    x, y = np.meshgrid(xs, xs)
    cap = depth_m - (x * x + y * y) / (2 * radius)
    assert layer.force_n(cap, pitch * pitch) == pytest.approx(layer.sphere_force_n(radius, depth_m), rel=0.01)


@pytest.mark.parametrize("kwargs", [{"young_modulus_pa": 0.0}, {"poisson_ratio": 1.0}, {"thickness_m": -1e-3},
                                    {"young_modulus_pa": float("nan")}])
def test_bad_parameters_raise(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        ElasticLayer(**kwargs)
