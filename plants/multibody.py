"""MultibodyPlant builders shared by planar robots: single support rooted at the stance foot, and the open
chain of the strike on a massless planar base."""

from __future__ import annotations


def pinned_plant(add_robot):
    """A finalized continuous MultibodyPlant with ``add_robot(plant, world_frame)``: single
    support rooted at the stance foot."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    add_robot(plant, plant.world_frame())
    plant.Finalize()
    return plant


def planar_impact_plant(add_robot):
    """The same robot on a massless planar base (x and z translation) at the stance foot: the
    open chain of a planar strike, with the base's two coordinates first."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import PrismaticJoint, SpatialInertia

    plant = MultibodyPlant(0.0)
    base_x = plant.AddRigidBody("base_x", SpatialInertia.Zero())
    base_z = plant.AddRigidBody("base_z", SpatialInertia.Zero())
    plant.AddJoint(PrismaticJoint("x", plant.world_frame(), base_x.body_frame(), [1.0, 0.0, 0.0]))
    plant.AddJoint(PrismaticJoint("z", base_x.body_frame(), base_z.body_frame(), [0.0, 0.0, 1.0]))
    add_robot(plant, base_z.body_frame())
    plant.Finalize()
    return plant
