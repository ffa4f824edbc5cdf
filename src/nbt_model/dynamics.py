"""Dynamics of the NBT (ch. 11, app. D) on Pinocchio: centre of mass, leg torques, weight split.

:class:`RobotDynamics` builds one immutable Pinocchio model (free-flyer base) from
``urdf/nbt.urdf`` and keeps its own scratch data. Joint angles are given as a mapping by URDF
joint name (unnamed joints at 0) or as a (16,) array in :data:`~nbt_model.urdf_gen.JOINT_NAMES`
order. Positions are in base_link (thesis {1}, REP 103 axes) [m]; forces are in world axes [N]
(z up); ``base_orientation`` is the rotation world <- base_link (3, 3), identity (level body)
by default.

Leg torques follow eq. 11.5, tau = M(q) qdd + V(q, qd) + G(q), computed with Pinocchio's RNEA
(the iterative Newton-Euler of eq. 11.1 outwards and 11.2 inwards) with the body held still, and
with the floor force F on the foot entering as tau -= J^T F (J: the Jacobian of the point where
F acts). Sign convention: tau is the torque the motor applies to the child link about the
joint axis, F is the force the floor exerts on the foot.

The weight split (eq. 11.3 two legs, eq. 11.4 four legs, app. D) distributes m g over the
supporting feet by the horizontal position of the CM; see :func:`weight_split`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pinocchio
from numpy.typing import ArrayLike

from nbt_common import LEGS
from nbt_model.geometry import joint_names
from nbt_model.urdf_gen import GRAVITY, JOINT_NAMES, URDF_PATH

__all__ = [
    "DynamicsError",
    "InvalidSupportSet",
    "DegenerateSupport",
    "WeightSplit",
    "weight_split",
    "RobotDynamics",
]


class DynamicsError(ValueError):
    """Invalid input to the dynamics model."""


class InvalidSupportSet(DynamicsError):
    """The support legs are not 2 to 4 distinct legs of LEGS."""


class DegenerateSupport(DynamicsError):
    """The supporting feet do not span a line (2 legs) or an area (3, 4 legs)."""


@dataclasses.dataclass(frozen=True)
class WeightSplit:
    """Vertical floor loads [N] per supporting leg (summing to m g) and whether the CM is
    inside the support (every load >= 0; for two legs: the CM projects between the feet)."""

    loads: Mapping[str, float]
    supported: bool


def _xy(value: ArrayLike, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape[-1:] == (3,):
        array = array[..., :2]
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise DynamicsError(f"{name}={value!r}: expected 2 (or 3) finite numbers")
    return array


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _signed_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray, inside: np.ndarray) -> float:
    """Distance [m] of ``point`` from the line a-b, positive on the side of ``inside``."""
    direction = b - a
    length = float(np.hypot(*direction))
    if length <= 0.0:
        raise DegenerateSupport(f"feet {a} and {b} coincide")
    d = _cross2(direction, point - a) / length
    return d if _cross2(direction, inside - a) >= 0.0 else -d


def _check_support(support_legs: Iterable[str]) -> tuple[str, ...]:
    legs = tuple(support_legs)
    if len(set(legs)) != len(legs) or not 2 <= len(legs) <= 4 or any(leg not in LEGS for leg in legs):
        raise InvalidSupportSet(f"support_legs={legs!r}: expected 2 to 4 distinct legs of {LEGS}")
    return tuple(leg for leg in LEGS if leg in legs)


def weight_split(
    support_legs: Iterable[str], cm_xy: ArrayLike, feet_xy: Mapping[str, ArrayLike], weight_n: float
) -> WeightSplit:
    """Split the weight ``weight_n`` = m g [N] over the supporting feet (ch. 11, app. D).

    ``cm_xy`` and ``feet_xy`` are horizontal positions [m] (x, y; a z component is ignored) in
    any one frame whose x-y plane is parallel to the floor.

    - Two legs, eq. 11.3: the lever rule along the line between the feet (the point-load diagram
      of Fig. D.1), with L_CM->A, L_CM->B measured along that line from the CM's projection.
    - Three legs (not in the thesis): the unique static solution, the CM's barycentric
      coordinates in the foot triangle.
    - Four legs, eq. 11.4 as corrected (docs/thesis_deviations.md): with L_CM->L, L_CM->R,
      L_CM->F, L_CM->B the distances from the CM to the left (LF-LR), right (RF-RR), front
      (LF-RF) and back (LR-RR) foot lines, F_LF = L_R / (L_L + L_R) * L_B / (L_F + L_B) m g, and
      likewise; the thesis prints L_CM->R where L_CM->B belongs in the second factor of 11.4a/b.

    Distances are signed (positive inside), so the loads always sum to ``weight_n``; a load
    below zero means the CM is outside the support (``supported`` False): the robot tips.
    """
    legs = _check_support(support_legs)
    if not (math.isfinite(weight_n) and weight_n > 0.0):
        raise DynamicsError(f"weight_n={weight_n!r}: expected a positive finite number")
    cm = _xy(cm_xy, "cm_xy")
    missing = [leg for leg in legs if leg not in feet_xy]
    if missing:
        raise DynamicsError(f"feet_xy lacks the support legs {missing}")
    feet = {leg: _xy(feet_xy[leg], f"feet_xy[{leg!r}]") for leg in legs}
    if len(legs) == 2:
        a, b = (feet[leg] for leg in legs)
        span = b - a
        length_sq = float(span @ span)
        if length_sq <= 0.0:
            raise DegenerateSupport(f"feet of {legs} coincide")
        t = float((cm - a) @ span) / length_sq  # L_CM->A / (L_CM->A + L_CM->B)
        fractions = {legs[0]: 1.0 - t, legs[1]: t}
        supported = 0.0 <= t <= 1.0
    elif len(legs) == 3:
        a, b, c = (feet[leg] for leg in legs)
        area = _cross2(b - a, c - a)
        if abs(area) <= 0.0:
            raise DegenerateSupport(f"feet of {legs} are collinear")
        wb = _cross2(cm - a, c - a) / area
        wc = _cross2(b - a, cm - a) / area
        fractions = {legs[0]: 1.0 - wb - wc, legs[1]: wb, legs[2]: wc}
        supported = min(fractions.values()) >= 0.0
    else:
        centre = np.mean(list(feet.values()), axis=0)
        left = _signed_distance(cm, feet["lf"], feet["lr"], centre)
        right = _signed_distance(cm, feet["rf"], feet["rr"], centre)
        front = _signed_distance(cm, feet["lf"], feet["rf"], centre)
        back = _signed_distance(cm, feet["lr"], feet["rr"], centre)
        if left + right <= 0.0 or front + back <= 0.0:
            raise DegenerateSupport("the four feet do not span an area")
        to_left, to_right = right / (left + right), left / (left + right)
        to_front, to_back = back / (front + back), front / (front + back)
        fractions = {"lf": to_left * to_front, "rf": to_right * to_front,
                     "lr": to_left * to_back, "rr": to_right * to_back}
        supported = min(left, right, front, back) >= 0.0
    return WeightSplit({leg: weight_n * f for leg, f in fractions.items()}, supported)


def _rotation(base_orientation: ArrayLike | None) -> np.ndarray:
    if base_orientation is None:
        return np.eye(3)
    rot = np.asarray(base_orientation, dtype=float)
    if rot.shape != (3, 3) or not np.all(np.isfinite(rot)) or not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9):
        raise DynamicsError("base_orientation: expected a (3, 3) rotation matrix")
    return rot


class RobotDynamics:
    """Pinocchio model of the NBT with a free-flyer base; build once, then query.

    Not thread-safe (one scratch data per instance): give each thread its own instance.
    """

    def __init__(self, urdf_path: Path | str = URDF_PATH, gravity: float = GRAVITY) -> None:
        if not (math.isfinite(gravity) and gravity > 0.0):
            raise DynamicsError(f"gravity={gravity!r}: expected a positive finite number")
        self.model = pinocchio.buildModelFromUrdf(str(urdf_path), pinocchio.JointModelFreeFlyer())
        self.model.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
        self._data = self.model.createData()
        self.joint_names: tuple[str, ...] = JOINT_NAMES
        missing = [n for n in JOINT_NAMES if not self.model.existJointName(n)]
        if missing:
            raise DynamicsError(f"{urdf_path}: joints missing: {missing}")
        ids = [self.model.getJointId(n) for n in JOINT_NAMES]
        self._q_index = np.array([self.model.joints[i].idx_q for i in ids])
        self._v_index = np.array([self.model.joints[i].idx_v for i in ids])
        self._leg_v = {leg: np.array([self.model.joints[self.model.getJointId(n)].idx_v for n in joint_names(leg)])
                       for leg in LEGS}
        self._foot_frame = {leg: self._frame_id(f"{leg}_foot") for leg in LEGS}
        self.total_mass = float(pinocchio.computeTotalMass(self.model))
        """Total mass m [kg] (Table 3.1: 1.3376 kg)."""
        self.gravity = float(-self.model.gravity.linear[2])
        """g [m/s^2]."""
        leg_prefixes = tuple(f"{leg}_" for leg in LEGS)
        self._upper_body = [j for j in range(1, self.model.njoints)
                            if not self.model.names[j].startswith(leg_prefixes)]

    def _frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise DynamicsError(f"URDF has no frame {name!r}")
        return self.model.getFrameId(name)

    # -- configuration ----------------------------------------------------------------------
    def _vector(self, values: Mapping[str, float] | ArrayLike | None, what: str) -> np.ndarray:
        out = np.zeros(len(JOINT_NAMES))
        if values is None:
            return out
        if isinstance(values, Mapping):
            index = {n: i for i, n in enumerate(JOINT_NAMES)}
            for name, value in values.items():
                if name not in index:
                    raise DynamicsError(f"{what}: unknown joint {name!r}")
                out[index[name]] = value
        else:
            array = np.asarray(values, dtype=float)
            if array.shape != out.shape:
                raise DynamicsError(f"{what}: expected shape {out.shape}, got {array.shape}")
            out[:] = array
        if not np.all(np.isfinite(out)):
            raise DynamicsError(f"{what}: non-finite value")
        return out

    def _configuration(self, q_joints: Mapping[str, float] | ArrayLike, base_orientation: ArrayLike | None) -> np.ndarray:
        q = pinocchio.neutral(self.model)
        q[3:7] = pinocchio.Quaternion(_rotation(base_orientation)).coeffs()
        q[self._q_index] = self._vector(q_joints, "q")
        return q

    def _velocity(self, values: Mapping[str, float] | ArrayLike | None, what: str) -> np.ndarray:
        v = np.zeros(self.model.nv)
        v[self._v_index] = self._vector(values, what)
        return v

    # -- kinematic quantities ---------------------------------------------------------------
    def centre_of_mass(self, q_joints: Mapping[str, float] | ArrayLike) -> np.ndarray:
        """Centre of mass of the whole robot in base_link [m] (ch. 11, calc_cm)."""
        return np.array(pinocchio.centerOfMass(self.model, self._data, self._configuration(q_joints, None)))

    def upper_body_centre_of_mass(self, q_joints: Mapping[str, float] | ArrayLike = None) -> np.ndarray:
        """Centre of mass of body + hip + neck + head in base_link [m] (thesis: x = 0.0056 m)."""
        pinocchio.forwardKinematics(self.model, self._data, self._configuration(q_joints, None))
        moment, mass = np.zeros(3), 0.0
        for j in self._upper_body:
            inertia = self.model.inertias[j]
            moment += inertia.mass * self._data.oMi[j].act(inertia.lever)
            mass += inertia.mass
        return moment / mass

    def foot_positions(self, q_joints: Mapping[str, float] | ArrayLike) -> dict[str, np.ndarray]:
        """Foot points (foot-sphere centres) in base_link [m] per leg."""
        pinocchio.framesForwardKinematics(self.model, self._data, self._configuration(q_joints, None))
        return {leg: self._data.oMf[f].translation.copy() for leg, f in self._foot_frame.items()}

    def foot_jacobian(
        self,
        leg: str,
        q_joints: Mapping[str, float] | ArrayLike,
        point: ArrayLike | None = None,
        base_orientation: ArrayLike | None = None,
    ) -> np.ndarray:
        """d(point velocity, world axes)/d(theta1, theta2, theta3 of ``leg``), shape (3, 3).

        ``point`` [m, base_link] is a point fixed to the lower leg (default: the foot point),
        e.g. the contact point at the bottom of the foot sphere.
        """
        self._check_leg(leg)
        self._update_jacobians(self._configuration(q_joints, base_orientation))
        return self._point_jacobian(leg, point)

    def _check_leg(self, leg: str) -> None:
        if leg not in self._foot_frame:
            raise DynamicsError(f"unknown leg {leg!r}; expected one of {LEGS}")

    def _update_jacobians(self, config: np.ndarray) -> None:
        pinocchio.computeJointJacobians(self.model, self._data, config)
        pinocchio.updateFramePlacements(self.model, self._data)

    def _point_jacobian(self, leg: str, point: ArrayLike | None) -> np.ndarray:
        """The point Jacobian of ``leg`` after :meth:`_update_jacobians`."""
        frame = self._foot_frame[leg]
        jac = pinocchio.getFrameJacobian(self.model, self._data, frame, pinocchio.LOCAL_WORLD_ALIGNED)
        cols = self._leg_v[leg]
        linear, angular = jac[:3, cols], jac[3:, cols]
        if point is None:
            return linear.copy()
        p = np.asarray(point, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise DynamicsError(f"point={point!r}: expected 3 finite numbers")
        base = self._data.oMi[1]
        lever = base.rotation @ p + base.translation - self._data.oMf[frame].translation
        skew = np.array([[0.0, -lever[2], lever[1]], [lever[2], 0.0, -lever[0]], [-lever[1], lever[0], 0.0]])
        return linear - skew @ angular  # v_p = v_f + omega x (p - p_f) = v_f - (p - p_f) x omega

    # -- dynamics ---------------------------------------------------------------------------
    def _torques(
        self,
        config: np.ndarray,
        qd: Mapping[str, float] | ArrayLike | None,
        qdd: Mapping[str, float] | ArrayLike | None,
        foot_forces: Mapping[str, tuple[np.ndarray, ArrayLike | None]],
    ) -> dict[str, np.ndarray]:
        """Leg torques of eq. 11.5 for every leg, minus J^T F for ``foot_forces``
        (leg -> (force [N, world], point [m, base_link] or None))."""
        tau = pinocchio.rnea(self.model, self._data, config, self._velocity(qd, "qd"), self._velocity(qdd, "qdd"))
        out = {leg: np.array(tau[self._leg_v[leg]]) for leg in LEGS}
        if foot_forces:
            self._update_jacobians(config)
            for leg, (force, point) in foot_forces.items():
                out[leg] -= self._point_jacobian(leg, point).T @ force
        return out

    def leg_torques(
        self,
        leg: str,
        q: Mapping[str, float] | ArrayLike,
        qd: Mapping[str, float] | ArrayLike | None = None,
        qdd: Mapping[str, float] | ArrayLike | None = None,
        foot_force: ArrayLike | None = None,
        *,
        contact_point: ArrayLike | None = None,
        base_orientation: ArrayLike | None = None,
    ) -> np.ndarray:
        """Joint torques (theta1, theta2, theta3) [N m] of ``leg``, eq. 11.5 via RNEA.

        tau = M(q) qdd + V(q, qd) + G(q) - J^T F with the body held still (the thesis' per-leg
        manipulator), F = ``foot_force`` [N, world] from the floor on the foot acting at
        ``contact_point`` [m, base_link] (default the foot point). Rates and accelerations of
        other joints enter only through their own legs, so pass the full vectors if you have
        them. ``base_orientation`` sets the direction of gravity in the body.
        """
        self._check_leg(leg)
        forces = {}
        if foot_force is not None:
            force = np.asarray(foot_force, dtype=float)
            if force.shape != (3,) or not np.all(np.isfinite(force)):
                raise DynamicsError(f"foot_force={foot_force!r}: expected 3 finite numbers")
            forces[leg] = (force, contact_point)
        return self._torques(self._configuration(q, base_orientation), qd, qdd, forces)[leg]

    def _split(self, support_legs: Iterable[str], config: np.ndarray) -> WeightSplit:
        """The split with the base at the origin in the configuration's orientation, so that
        positions come out in world axes."""
        cm = pinocchio.centerOfMass(self.model, self._data, config)  # also updates oMi
        pinocchio.updateFramePlacements(self.model, self._data)
        feet = {leg: self._data.oMf[f].translation for leg, f in self._foot_frame.items()}
        return weight_split(support_legs, cm, feet, self.total_mass * self.gravity)

    def weight_split(
        self,
        support_legs: Iterable[str],
        q_joints: Mapping[str, float] | ArrayLike,
        base_orientation: ArrayLike | None = None,
    ) -> WeightSplit:
        """:func:`weight_split` of m g with the CM and feet of ``q_joints``, horizontal in the
        world (positions rotated by ``base_orientation``)."""
        return self._split(support_legs, self._configuration(q_joints, base_orientation))

    def stance_torques(
        self,
        support_legs: Iterable[str],
        q: Mapping[str, float] | ArrayLike,
        qd: Mapping[str, float] | ArrayLike | None = None,
        qdd: Mapping[str, float] | ArrayLike | None = None,
        *,
        base_orientation: ArrayLike | None = None,
    ) -> tuple[dict[str, np.ndarray], WeightSplit]:
        """Joint torques [N m] of every leg with the weight split over ``support_legs``.

        Each supporting foot carries its vertical load of :meth:`weight_split` (eq. 11.3/11.4)
        through tau = ... - J^T F (eq. 11.5); swing legs carry no load. Returns the torques per
        leg (LEGS order) and the split used.
        """
        config = self._configuration(q, base_orientation)
        split = self._split(support_legs, config)
        forces = {leg: (np.array([0.0, 0.0, load]), None) for leg, load in split.loads.items()}
        torques = self._torques(config, qd, qdd, forces)
        return torques, split
