"""The fruit varieties' default physical parameters (tomato, white and black table grape), with their sources."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Variety:
    """Default physical parameters of one fruit variety; every value's source is in VARIETIES below."""

    mesh_file: str
    semi_axes_m: tuple[float, float, float]
    mass_kg: float
    young_modulus_pa: float
    poisson_ratio: float
    damping_s: float
    friction: float
    detach_force_n: float
    burst_strain: float
    stem_stiffness_n_m: float


# Sources. Sizes and masses: the paper's Experiments section (a tomato of about 6 cm, table grapes of about 2 cm) with
# the density of fruit flesh (about 1.0-1.06 g/cm^3): a 6 x 6 x 5.2 cm ellipsoid of 1.02 g/cm^3 weighs 0.1 kg; the
# white grape (2.1 x 2.1 x 2.4 cm, elongated like Italia/Thompson berries) 5.9 g; the black one is a little smaller
# (2.0 x 2.0 x 2.2 cm, 4.8 g). Stiffness: apparent Young's modulus of whole-fruit compression, 0.05-0.3 MPa for
# grape berries (estimate; the paper says they are much softer than the DIGIT elastomer); tomato 1.5 MPa (estimate:
# ripe tomatoes compressed between plates show about 2-10 N per mm at 1 mm, which the Hertz contact of a 3 cm radius
# turns into E of about 0.7-3 MPa; 1.5 MPa gives 4.6 N/mm, three times the 0.5 MPa of the simulated DIGIT gel, so the
# tomato imprints the gel like a firm object while a grape deforms itself); black softer than white, fitted to Table I
# (chosen so that it needs more compression and tightenings, as in the paper's 18.5 % vs 13.8 % and 2.67 vs 1.33
# slips). Poisson ratio 0.4: soft, water-rich tissue (estimate;
# 0.3-0.49 in fruit texture literature). Pedicel detachment force: table-grape berries roughly 1-4 N in the literature
# on berry drop/shatter; here white 1.0 N, black 1.3 N (a stronger pedicel, fitted to Table I's slip ordering), kept
# at the low end because a berry sliding between the gels under more stem tension (white > 1.5 N, black > 1.3 N)
# blew up in PyBullet (docs/notes/fruit-model.md); tomato: the paper calls its connection weak (fewest slips), 2.0 N
# of tension on top of its 1 N weight (the brief's 2-5 N, at the low end for the same reason). Friction: coefficient
# of the fruit skin; Bullet multiplies it by the lateral friction of the touching rigid body (the gel), 0.6-0.8 for wet
# fruit skin on silicone (estimate). Burst: compression at which the skin splits, about 25-35 % for grape berries and
# 30 % for tomatoes in compression tests (estimate); the paper's undamaged grasps compressed 14-19 %, so bursting is
# above that. Damping: 5 ms; >= time_step / 2 is required for the explicit elasticity, and 5 ms was more robust than
# 10 ms in the grip trials at 1/720 s (the coarse meshes' step); the viscous stress it adds at the paper's 5 mm/s
# pulls is < 1 %.
# Stem stiffness: 3000 N/m, a pulled fruit follows the gripper 0.3-0.7 mm before it comes off. A real pedicel gives a
# few millimetres (estimate: 400 N/m), but with 400-1000 N/m a black grape held at the limit of slipping blew up in
# 2 of 8 grip trials, so the shipped value is the softest that passed all of them (measured).
VARIETIES: dict[str, Variety] = {
    "tomato": Variety("tomato.vtk", (0.030, 0.030, 0.026), 0.100, 1.5e6, 0.40, 0.005, 0.7, 2.0, 0.30, 3000.0),
    "white_grape": Variety("grape_white.vtk", (0.0105, 0.0105, 0.0120), 0.0059, 1.2e5, 0.40, 0.005, 0.6, 1.0, 0.30,
                           3000.0),
    "black_grape": Variety("grape_black.vtk", (0.0100, 0.0100, 0.0110), 0.0048, 0.8e5, 0.40, 0.005, 0.6, 1.3, 0.30,
                           3000.0),
}

# World positions (m) of fruits and bunches stay within this of the origin, well beyond the arm's 0.855 m reach
# around the workspace (the Panda's base is at x = -0.55 m).
WORLD_LIMIT_M = 1.5
