"""The Cartesian impedance that holds the free hand: a 6-DoF spring-damper to the commanded pose.

The Franka runs a Cartesian impedance controller: the joint torques tau = J^T F render a spring-damper between the
end-effector and its commanded pose, saturated by the joint torque limits. Here the arm is kinematic
(vt_gym.sim.arm) and the hand a free multibody; the same law is applied as an explicit world-frame force at the
TCP (the gel centre midpoint, the Franka Hand's end-effector frame) and a torque on the hand, once per physics step.
The wrench is scaled down uniformly when J^T F would pass a joint's torque limit, as a saturated torque command.

Gains (vt_gym.sim.robot.RobotParams carries them with their sources): 3000 N/m and 300 Nm/rad are the stiffest the
Franka's Cartesian impedance takes (libfranka ``setCartesianImpedance``, the examples' default behaviour), and the
damping is critical, D = 2 sqrt(K m), as libfranka's cartesian_impedance_control example sets it. Explicit
integration at the physics step h is stable and close to the continuous spring-damper while K h^2 / m and
D h / m stay well below their limits (K h^2/m + 2 D h/m < 4): with the hand's 6.54 kg and 0.2 kg m^2
(vt_gym.sim.panda_urdf) at the rigid tasks' 1/120 s that is 0.032 and 0.36 (translation), 0.10 and 0.65
(rotation); at the FEM tasks' 1/1440 s 0.0002 and 0.030, 0.0007 and 0.054.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pybullet

from vt_gym.sim.client import client_id
from vt_gym.sim.kinematics import rotation_error

# Franka Panda joint torque limits (Nm), "Limits for Panda" of the Franka Control Interface documentation.
PANDA_TORQUE_LIMITS_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)


class CartesianImpedance:
    """Spring-damper from the hand's TCP to the commanded TCP pose, applied to body ``hand`` each physics step.

    ``reaction_n``: the external force the spring-damper holds against at the last physics step, -F (N, world):
    at rest it equals the contact forces on the hand, the counterpart of the Franka's end-effector force estimate.
    """

    def __init__(self, client, hand: int, tcp_link: int, *, stiffness_n_m: float, stiffness_nm_rad: float,
                 mass_kg: float, inertia_kg_m2: float) -> None:
        self._client_id = client_id(client)
        self.hand = hand
        self.tcp_link = tcp_link
        self.stiffness_n_m = stiffness_n_m
        self.stiffness_nm_rad = stiffness_nm_rad
        self.damping_n_s_m = 2.0 * math.sqrt(stiffness_n_m * mass_kg)
        self.damping_nm_s_rad = 2.0 * math.sqrt(stiffness_nm_rad * inertia_kg_m2)
        self.target_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.target_orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
        # J^T of the arm at the commanded joints (7 rows of 6), for the torque limits; None: unlimited
        self._jacobian_t: list[list[float]] | None = None
        self._free_wrench = math.inf  # wrench norm (N and Nm mixed, as J^T mixes them) that cannot saturate
        self.force_n = (0.0, 0.0, 0.0)  # applied at the last physics step (world)
        self.torque_nm = (0.0, 0.0, 0.0)
        self.saturation = 1.0  # scale applied at the last physics step (1: within the limits)

    @property
    def reaction_n(self) -> tuple[float, float, float]:
        fx, fy, fz = self.force_n
        return (-fx, -fy, -fz)

    def set_target(self, position_m: Sequence[float], orientation: Sequence[float],
                   jacobian: Sequence[Sequence[float]] | None) -> None:
        """New equilibrium pose (TCP, world) and the (6, 7) arm Jacobian there that maps the wrench to torques."""
        self.target_position_m = tuple(float(v) for v in position_m)
        self.target_orientation = tuple(float(v) for v in orientation)
        if jacobian is None:
            self._jacobian_t, self._free_wrench = None, math.inf
            return
        self._jacobian_t = [[float(v) for v in col] for col in zip(*jacobian)]
        # |tau_i| <= |J_i| |w| (Cauchy-Schwarz): below this wrench norm no joint can reach its limit, and the
        # product J^T w is skipped (nearly every physics step)
        self._free_wrench = min(limit / max(math.sqrt(sum(a * a for a in row)), 1e-12)
                                for row, limit in zip(self._jacobian_t, PANDA_TORQUE_LIMITS_NM))

    def rest(self) -> None:
        """Forget the last wrench (a teleport or a new episode)."""
        self.force_n = self.torque_nm = (0.0, 0.0, 0.0)
        self.saturation = 1.0

    def apply(self) -> None:
        """Read the TCP's pose and twist, apply the saturated spring-damper wrench for the next physics step."""
        cid = self._client_id
        state = pybullet.getLinkState(self.hand, self.tcp_link, 1, 1, physicsClientId=cid)
        (px, py, pz), orientation, (vx, vy, vz), (wx, wy, wz) = state[4], state[5], state[6], state[7]
        tx, ty, tz = self.target_position_m
        k, d = self.stiffness_n_m, self.damping_n_s_m
        force = [k * (tx - px) - d * vx, k * (ty - py) - d * vy, k * (tz - pz) - d * vz]
        ex, ey, ez = rotation_error(self.target_orientation, orientation)
        kr, dr = self.stiffness_nm_rad, self.damping_nm_s_rad
        torque = [kr * ex - dr * wx, kr * ey - dr * wy, kr * ez - dr * wz]
        scale = 1.0
        wrench = force + torque
        if self._jacobian_t is not None and sum(w * w for w in wrench) > self._free_wrench * self._free_wrench:
            for row, limit in zip(self._jacobian_t, PANDA_TORQUE_LIMITS_NM):
                tau = abs(sum(a * b for a, b in zip(row, wrench)))
                if tau * scale > limit:
                    scale = limit / tau
        if scale < 1.0:
            force = [f * scale for f in force]
            torque = [t * scale for t in torque]
        self.force_n, self.torque_nm, self.saturation = tuple(force), tuple(torque), scale
        pybullet.applyExternalForce(self.hand, -1, force, (px, py, pz), pybullet.WORLD_FRAME, physicsClientId=cid)
        pybullet.applyExternalTorque(self.hand, -1, torque, pybullet.WORLD_FRAME, physicsClientId=cid)
