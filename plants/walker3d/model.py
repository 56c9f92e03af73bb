"""The 3-D walker of the once-per-step balance study as a Drake MultibodyPlant (robot ``walker3d``).

One tree serves every phase of a step; a phase is a set of locked coordinates and
holonomic constraints on it (``plants.walker3d.engine``). The tree is rooted at the toe of
the stance foot (world origin; x forward along the stance foot, y left, z up; the stance
leg is always the right one, the swing leg the left: the leg swap mirrors y):

====  ======================  ==========================================================
 q     joint                   rotation (from the ground up; positive as written)
====  ======================  ==========================================================
 0     ``toe_pitch``  tp       stance foot about the toe line (+y): > 0 raises the heel
 1     ``ankle_pitch`` ap      stance leg about the foot's +y: > 0 moves the hip forward
 2     ``ankle_roll`` ai       stance leg about the pitched +x: > 0 moves the hip right (-y)
 3     ``stance_abduction`` j1 pelvis about the stance leg's +x at the hip: the stance hip's
                               abduction, > 0 moves the stance ankle outward (-y)
 4     ``hip_flexion`` hf      swing leg about the pelvis' -y (the hip axis): > 0 swings its foot forward
 5     ``swing_abduction`` j2  swing leg about its +x after flexion: > 0 moves its ankle outward (+y)
 6     ``trail_roll`` c1       trailing (swing-leg) foot about the leg's +x at the ankle
 7     ``trail_pitch`` c2      trailing foot about the rolled +y
====  ======================  ==========================================================

So the stance ankle's plantarflexion angle is ``-ap``; the trailing ankle's, in double
support, is ``c2`` (the foot rotates toe-down relative to the leg), its roll ``-c1``.
The abductions j1, j2 are rigid angles (locked coordinates that jump once per step).
The feet and the ankle intermediates are massless (their coordinates are kinematic: locked
where nothing constrains them). The pelvis is rigid with the stance leg (there is one hip
flexion joint); its mass sits on the hip axis (two 27 kg points, see ``pelvis_points``), so
its rotation about that axis carries no energy and which leg carries it is immaterial, which
keeps the strike and the leg swap consistent.
"""

from __future__ import annotations

import math

import numpy as np

from ..contract import Point

# Coordinates of the tree (the table above).
TP, AP, AI, J1, HF, J2, C1, C2 = range(8)
NQ = 8


def pelvis_points(mass: float, inertia: float) -> tuple[float, float]:
    """Two equal point masses at +-a on the hip axis with the pelvis' mass and its roll and yaw
    inertia (and none about the hip axis): (mass of each, a)."""
    return mass / 2.0, math.sqrt(inertia / mass)


def leg_points(mass: float, inertia: float) -> tuple[float, float]:
    """Two equal point masses on the leg axis, +-d about its centre of mass, with its transverse inertia."""
    return mass / 2.0, math.sqrt(inertia / mass)


def foot_offsets(p):
    """Heel, toe (on the centre line of the sole) and the toe's half width, in a foot frame whose
    origin is the ankle (x forward, z up): ((x, z) of heel, (x, z) of toe, half width)."""
    heel_x = p.ankle_to_toe - p.heel_to_toe
    return (heel_x, -p.sole_to_ankle), (p.ankle_to_toe, -p.sole_to_ankle), 0.5 * p.foot_width


def points(p) -> tuple[Point, ...]:
    """Points of the tree the engine tracks (positions, Jacobians, Jdot v): guards, constraints, masses."""
    (hx, hz), (tx, tz), w = foot_offsets(p)
    _, a = pelvis_points(p.pelvis_mass, p.pelvis_inertia)
    _, d = leg_points(p.leg_mass, p.leg_inertia)
    c = p.leg_length - p.leg_com_from_hip  # ankle to leg centre of mass
    L = p.leg_length
    return (
        Point("trail_toe", "trail_foot", (tx, 0.0, tz)),  # 0: double-support constraint
        Point("trail_toe_left", "trail_foot", (tx, w, tz)),  # 1: with 2, keeps the toe line level
        Point("trail_toe_right", "trail_foot", (tx, -w, tz)),  # 2
        Point("stance_heel", "stance_foot", (hx, 0.0, hz)),  # 3
        Point("stance_ankle", "stance_leg", (0.0, 0.0, 0.0)),  # 4
        Point("stance_hip", "stance_leg", (0.0, 0.0, L)),  # 5
        Point("swing_ankle", "swing_leg", (0.0, 0.0, -L)),  # 6
        Point("swing_ankle_x", "swing_leg", (1.0, 0.0, -L)),  # 7: with 6 and 8, the swing leg's frame
        Point("swing_ankle_y", "swing_leg", (0.0, 1.0, -L)),  # 8
        Point("pelvis_right", "pelvis", (0.0, -a, 0.0)),  # 9..14: the mass points (equimomental)
        Point("pelvis_left", "pelvis", (0.0, a, 0.0)),  # 10
        Point("stance_mass_low", "stance_leg", (0.0, 0.0, c - d)),  # 11
        Point("stance_mass_high", "stance_leg", (0.0, 0.0, c + d)),  # 12
        Point("swing_mass_low", "swing_leg", (0.0, 0.0, -L + c - d)),  # 13
        Point("swing_mass_high", "swing_leg", (0.0, 0.0, -L + c + d)),  # 14
        Point("swing_hip", "swing_leg", (0.0, 0.0, 0.0)),  # 15
    )


N_CONSTRAINT_POINTS = 3  # points 0..2 (their own generated module: the double-support right-hand side)
MASS_POINTS = (9, 10, 11, 12, 13, 14)
# After the strike the legs change roles and the world is mirrored: mass point k of the old
# tree is mass point MIRROR_MASS[k] of the new one (the pelvis' right point becomes the left).
MIRROR_MASS = {9: 10, 10: 9, 11: 13, 12: 14, 13: 11, 14: 12}


def mass_of_points(p) -> np.ndarray:
    mp, _ = pelvis_points(p.pelvis_mass, p.pelvis_inertia)
    ml, _ = leg_points(p.leg_mass, p.leg_inertia)
    return np.array([mp, mp, ml, ml, ml, ml])


def build_plant(p, trailing_foot: bool = True):
    """The finalized continuous MultibodyPlant of the walker (the tree of the module docstring).

    ``trailing_foot=False``: without the trailing foot's two joints (coordinates 0..5), the plant
    the dynamics come from. With them the plant is for kinematics only: the foot is massless,
    and a massless leaf makes Drake's mass matrix divide by zero, so there it carries a
    placeholder 1 kg that nothing reads (only its points, Jacobians and Jdot v are used).
    """
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import FixedOffsetFrame, RevoluteJoint, RotationalInertia, SpatialInertia

    plant = MultibodyPlant(0.0)
    zero = SpatialInertia.Zero()
    (hx, hz), (tx, tz), _ = foot_offsets(p)

    def leg(name, com_z):
        # a slender rod: the chosen transverse inertia about its centre of mass, none about its axis
        I = RotationalInertia(p.leg_inertia, p.leg_inertia, 0.0)
        return plant.AddRigidBody(name, SpatialInertia.MakeFromCentralInertia(p.leg_mass, [0.0, 0.0, com_z], I))

    stance_foot = plant.AddRigidBody("stance_foot", zero)
    stance_talus = plant.AddRigidBody("stance_talus", zero)
    stance_leg = leg("stance_leg", p.leg_length - p.leg_com_from_hip)
    pelvis = plant.AddRigidBody(
        "pelvis",
        SpatialInertia.MakeFromCentralInertia(
            p.pelvis_mass, [0.0, 0.0, 0.0], RotationalInertia(p.pelvis_inertia, 0.0, p.pelvis_inertia)
        ),
    )
    swing_thigh = plant.AddRigidBody("swing_hip_link", zero)
    swing_leg = leg("swing_leg", -p.leg_com_from_hip)
    if trailing_foot:
        trail_talus = plant.AddRigidBody("trail_talus", zero)
        trail_foot = plant.AddRigidBody(
            "trail_foot", SpatialInertia.MakeFromCentralInertia(1.0, [0.0, 0.0, 0.0], RotationalInertia(1.0, 1.0, 1.0))
        )

    def frame(name, body, xyz):
        return plant.AddFrame(FixedOffsetFrame(name, body.body_frame(), RigidTransform(list(xyz))))

    x, y = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]
    h = 0.5 * p.hip_width
    joints = [
        RevoluteJoint("toe_pitch", plant.world_frame(), frame("stance_toe", stance_foot, (tx, 0.0, tz)), y),
        RevoluteJoint("ankle_pitch", stance_foot.body_frame(), stance_talus.body_frame(), y),
        RevoluteJoint("ankle_roll", stance_talus.body_frame(), stance_leg.body_frame(), x),
        RevoluteJoint(
            "stance_abduction",
            frame("stance_hip", stance_leg, (0.0, 0.0, p.leg_length)),
            frame("pelvis_stance_hip", pelvis, (0.0, -h, 0.0)),
            x,
        ),
        RevoluteJoint(
            "hip_flexion", frame("pelvis_swing_hip", pelvis, (0.0, h, 0.0)), swing_thigh.body_frame(), [0.0, -1.0, 0.0]
        ),
        RevoluteJoint("swing_abduction", swing_thigh.body_frame(), swing_leg.body_frame(), x),
    ]
    if trailing_foot:
        joints += [
            RevoluteJoint(
                "trail_roll", frame("swing_ankle", swing_leg, (0.0, 0.0, -p.leg_length)), trail_talus.body_frame(), x
            ),
            RevoluteJoint("trail_pitch", trail_talus.body_frame(), trail_foot.body_frame(), y),
        ]
    joints = [plant.AddJoint(j) for j in joints]
    for j in joints[1:]:
        if j.name() not in ("stance_abduction", "swing_abduction"):
            plant.AddJointActuator(j.name(), j)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -p.gravity])
    plant.Finalize()
    order = [plant.GetJointByName(j.name()).position_start() for j in joints]
    if order != list(range(len(joints))):
        raise RuntimeError(f"walker3d: unexpected coordinate order {order}")
    return plant
