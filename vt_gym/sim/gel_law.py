"""The DIGIT gel as an elastic layer bonded to a rigid backing: pressure from local indentation (pure NumPy).

A thin elastic layer on a rigid base, pressed by a body much wider than it is thick, behaves as an elastic (Winkler)
foundation: each point's pressure depends on its own indentation only, p = E* d / t with E* = E / (1 - nu^2)
(Johnson, Contact Mechanics, 1985, Sec. 5.9, "the elastic foundation model"). The one law gives both the force on
the finger (the pressure integrated over the indented area) and, inverted, the indentation a given force makes. In
vt-gym the force comes from the physics and the law is used inverted (vt_gym.tactile.depth.law_imprint).

Known limit: the foundation ignores the lateral coupling of the layer (its shear), so the indentation ends sharply
at the contact's edge instead of spreading; and for nu -> 0.5 a bonded incompressible layer is stiffer than
E / (1 - nu^2) / t under wide contacts (Johnson Sec. 5.9). The renderer's Gaussian smoothing stands for the spread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# The gel models a DIGIT and the robot can follow (RobotParams.gel_model, DigitConfig.gel_model): this module's
# elastic layer, the imprint solved from the pad's force (the default), or the geometric overlap rendered whatever the
# force (per_point_spring, the earlier model). In both the pads give through Bullet's spring per contact point
# (docs/gel.md).
PER_POINT_SPRING = "per_point_spring"
ELASTIC_LAYER = "elastic_layer"
GEL_MODELS = (PER_POINT_SPRING, ELASTIC_LAYER)
# Poisson's ratio of the DIGIT silicone: elastomers are nearly incompressible (source: Johnson 1985 Sec. 5.9 and
# any silicone datasheet, nu ~ 0.49-0.5); the same value the FEM imprint used for the gel before this model.
GEL_POISSON_RATIO = 0.5
# Young's modulus and thickness come from the DIGIT config (vt_gym.tactile.config.DigitConfig: gel_young_modulus_pa,
# 0.5 MPa, an estimate for soft silicone of 0.1-1 MPa; gel_thickness_m, 3 mm, the URDF's pad). These are the defaults
# for a layer built without them (the law's own tests, the bench).
DEFAULT_YOUNG_MODULUS_PA = 5.0e5
DEFAULT_THICKNESS_M = 3.0e-3


@dataclass(frozen=True)
class ElasticLayer:
    """An elastic layer of modulus E, Poisson ratio nu and thickness t on a rigid backing."""

    young_modulus_pa: float = DEFAULT_YOUNG_MODULUS_PA
    poisson_ratio: float = GEL_POISSON_RATIO
    thickness_m: float = DEFAULT_THICKNESS_M

    def __post_init__(self) -> None:
        if not (self.young_modulus_pa > 0.0 and math.isfinite(self.young_modulus_pa)):
            raise ValueError(f"young_modulus_pa must be a positive finite number, got {self.young_modulus_pa!r}")
        if not 0.0 <= self.poisson_ratio < 1.0:  # nu = 0.5 is allowed: E* = 4/3 E stays finite
            raise ValueError(f"poisson_ratio must lie in [0, 1), got {self.poisson_ratio!r}")
        if not (self.thickness_m > 0.0 and math.isfinite(self.thickness_m)):
            raise ValueError(f"thickness_m must be a positive finite number, got {self.thickness_m!r}")

    @property
    def plane_strain_modulus_pa(self) -> float:
        """E* = E / (1 - nu^2)."""
        return self.young_modulus_pa / (1.0 - self.poisson_ratio**2)

    @property
    def stiffness_per_area_pa_m(self) -> float:
        """Foundation modulus k = E* / t (pressure per metre of indentation, N/m^3)."""
        return self.plane_strain_modulus_pa / self.thickness_m

    # ------------------------------------------------------------------ any indentation field
    def pressure_pa(self, indentation_m: np.ndarray) -> np.ndarray:
        """p = E* d / t per point; the indentation is clipped to [0, t] (a point cannot sink past the backing)."""
        d = np.clip(np.asarray(indentation_m, dtype=float), 0.0, self.thickness_m)
        return self.stiffness_per_area_pa_m * d

    def force_n(self, indentation_m: np.ndarray, cell_area_m2: float) -> float:
        """Normal force of an indentation field sampled on a grid of cells of ``cell_area_m2``: sum p dA."""
        d = np.asarray(indentation_m)
        if d.size == 0:
            return 0.0
        clipped = np.clip(d, 0.0, self.thickness_m, dtype=np.float64)
        return float(self.stiffness_per_area_pa_m * cell_area_m2 * clipped.sum())

    # ------------------------------------------------------------------ a rigid sphere (closed forms)
    def sphere_force_n(self, radius_m: float, indentation_m: float) -> float:
        """F = pi R E* d^2 / t: the paraboloid d - r^2 / (2R) integrated over its contact circle."""
        return math.pi * radius_m * self.stiffness_per_area_pa_m * max(indentation_m, 0.0) ** 2

    def sphere_indentation_m(self, radius_m: float, force_n: float) -> float:
        """The inverse: d = sqrt(F t / (pi R E*))."""
        return math.sqrt(max(force_n, 0.0) / (math.pi * radius_m * self.stiffness_per_area_pa_m))

    @staticmethod
    def sphere_contact_radius_m(radius_m: float, indentation_m: float) -> float:
        """a = sqrt(2 R d): where the sphere's surface meets the undeformed gel plane."""
        return math.sqrt(2.0 * radius_m * max(indentation_m, 0.0))
