"""pymunk builders for the planar Salto-1P-like robot (first version).

Three bodies, as in the thesis' stance simulation model (section 2.2, "Simulation Model",
Fig. 2.2, and Fig. 4.3): the chassis, a reaction-wheel tail pinned at the chassis CG, and a
point-like foot on a prismatic constraint along the leg axis through the CG. The leg spring,
the leg motor and the tail motor are forces/torques applied by the simulation each physics step.

pymunk frame: pymunk x = world x (forward), pymunk y = world z (up), gravity (0, -g). The
pymunk body angle is counter-clockwise with x right / z up, i.e. about world -y, so
``pitch = -body.angle`` (see :mod:`onboard.raibert` for the pitch convention).
In the chassis' local frame the leg points along local -y (toward the foot).
"""

from __future__ import annotations

from dataclasses import dataclass

import pymunk

__all__ = [
    "CT_CHASSIS",
    "CT_FOOT",
    "CT_GROUND",
    "ROBOT_GROUP",
    "RobotBodies",
    "add_chassis",
    "add_leg",
    "add_tail",
    "build_robot",
]

CT_GROUND = 1
"""Collision type of terrain shapes."""
CT_FOOT = 2
"""Collision type of the foot (toe) circle."""
CT_CHASSIS = 3
"""Collision type of the chassis box (touching terrain = fallen)."""
ROBOT_GROUP = 1
"""ShapeFilter group of the robot: its own shapes never collide with each other."""


@dataclass
class RobotBodies:
    """Handles to the pymunk objects of one robot."""

    chassis: pymunk.Body
    wheel: pymunk.Body
    foot: pymunk.Body
    chassis_shape: pymunk.Poly
    foot_shape: pymunk.Circle
    groove: pymunk.GrooveJoint
    gear: pymunk.GearJoint
    pivot: pymunk.PivotJoint


def add_chassis(space: pymunk.Space, params) -> tuple[pymunk.Body, pymunk.Poly]:
    """Chassis body (mass ``params.chassis_mass``, inertia ``params.chassis_inertia``) with a
    box shape spanning ``params.body_half_width`` and ``params.body_bottom..body_top`` in its
    local frame (CG at the origin)."""
    body = pymunk.Body(params.chassis_mass, params.chassis_inertia)
    hw = params.body_half_width
    verts = [
        (-hw, params.body_bottom),
        (hw, params.body_bottom),
        (hw, params.body_top),
        (-hw, params.body_top),
    ]
    shape = pymunk.Poly(body, verts)
    shape.friction = params.body_friction
    shape.elasticity = 0.0
    shape.collision_type = CT_CHASSIS
    shape.filter = pymunk.ShapeFilter(group=ROBOT_GROUP)
    space.add(body, shape)
    return body, shape


def add_tail(space: pymunk.Space, chassis: pymunk.Body, params):
    """Reaction-wheel tail: a body without shapes pinned at the chassis CG (PivotJoint).

    Its mass ``params.wheel_mass`` sits at the CG so its rotation does not move the CG
    (Fig. 4.3); inertia ``params.wheel_inertia`` (Table 4.1 I_2 = 3.3e-5 kg m^2).
    """
    wheel = pymunk.Body(params.wheel_mass, params.wheel_inertia)
    wheel.position = chassis.position
    wheel.angle = chassis.angle
    pivot = pymunk.PivotJoint(chassis, wheel, (0.0, 0.0), (0.0, 0.0))
    pivot.collide_bodies = False
    space.add(wheel, pivot)
    return wheel, pivot


def add_leg(space: pymunk.Space, chassis: pymunk.Body, params, leg_length: float):
    """Foot body on a GrooveJoint along the chassis leg axis plus a GearJoint locking its
    rotation to the chassis. Groove ends = hard stops at ``params.leg.leg_min`` (crouched) and
    ``params.leg.leg_max`` (extended) from the CG (Table 4.1 r_min, r_max). The foot carries a
    circle of radius ``params.foot_radius`` (the toe), friction ``params.foot_friction``."""
    foot = pymunk.Body(params.foot_mass, params.foot_inertia)
    foot.angle = chassis.angle
    foot.position = chassis.local_to_world((0.0, -leg_length))
    shape = pymunk.Circle(foot, params.foot_radius)
    shape.friction = params.foot_friction
    shape.elasticity = 0.0
    shape.collision_type = CT_FOOT
    shape.filter = pymunk.ShapeFilter(group=ROBOT_GROUP)
    groove = pymunk.GrooveJoint(
        chassis, foot, (0.0, -params.leg.leg_min), (0.0, -params.leg.leg_max), (0.0, 0.0)
    )
    groove.collide_bodies = False
    gear = pymunk.GearJoint(chassis, foot, 0.0, 1.0)
    gear.collide_bodies = False
    space.add(foot, shape, groove, gear)
    return foot, shape, groove, gear


def build_robot(space: pymunk.Space, params, x: float, z: float, leg_length: float) -> RobotBodies:
    """Add a whole upright robot with its chassis CG at (x, z) and the given leg length."""
    chassis, cshape = add_chassis(space, params)
    chassis.position = (x, z)
    wheel, pivot = add_tail(space, chassis, params)
    foot, fshape, groove, gear = add_leg(space, chassis, params, leg_length)
    return RobotBodies(chassis, wheel, foot, cshape, fshape, groove, gear, pivot)
