"""The 3D Salto-1P as a MuJoCo model, built in one place from :class:`Sim3dParams`.

Bodies (SI, +z up; body frame: x forward, y left, z from the foot to the head):

* ``chassis`` on a free joint, mass ``chassis_mass``, inertia diag(I_x, I_y, I_z) about its CG
  (the origin), with the chassis box (touching the ground is a fall), the two thruster sites
  and the leg through the CG along body -z;
* ``wheel``: the tail as a reaction wheel at the CG on a hinge about body +y (joint ``tail``:
  the wheel's angle relative to the chassis), as in the planar model (Fig. 4.3);
* ``foot`` on a slide joint ``leg`` along body -z from the CG (its position is the leg length
  l, m), with hard stops at r_min and r_max, carrying the spherical toe.

No actuator of the leg or tail is in the model: the simulation applies the planar model's leg
force and motor torques (``sim2d._leg_physics``) as generalized forces each physics step. The
thrusters are MuJoCo actuators at their sites, force along the site's (the body's) +y, their
control limited to the asymmetric -5..+7 gram-force of section 1.4.
"""

from __future__ import annotations

from typing import Any

from ._mujoco import require_mujoco
from ._params import Sim3dParams

__all__ = ["build_model", "model_xml"]


def model_xml(p: Sim3dParams | None = None) -> str:
    """The MJCF text of the robot of ``p`` (default parameters when None) on a flat floor."""
    p = p if p is not None else Sim3dParams()
    q = p.planar
    lp = q.leg
    solref = f"{p.contact_timeconst!r} {p.contact_dampratio!r}"
    top, bottom = q.body_top, q.body_bottom
    fi = q.foot_inertia
    h, d = p.thruster_height, p.thruster_offset
    frange = f"{p.thruster_force_min!r} {p.thruster_force_max!r}"
    return f"""<mujoco model="salto1p">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{q.dt!r}" gravity="0 0 {-q.gravity!r}" integrator="Euler"/>
  <default>
    <geom condim="3" solref="{solref}"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" friction="{q.ground_friction!r} 0.005 0.0001"/>
    <body name="chassis" pos="0 0 {p.start_height!r}">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{q.chassis_mass!r}"
        diaginertia="{p.chassis_inertia_x!r} {q.chassis_inertia!r} {p.chassis_inertia_z!r}"/>
      <geom name="chassis" type="box" pos="0 0 {(top + bottom) / 2!r}"
        size="{q.body_half_width!r} {p.body_half_depth!r} {(top - bottom) / 2!r}"
        friction="{q.body_friction!r} 0.005 0.0001"/>
      <site name="thruster_front" pos="{d!r} 0 {h!r}"/>
      <site name="thruster_back" pos="{-d!r} 0 {h!r}"/>
      <body name="wheel">
        <joint name="tail" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="{q.wheel_mass!r}"
          diaginertia="{p.wheel_inertia_xz!r} {q.wheel_inertia!r} {p.wheel_inertia_xz!r}"/>
      </body>
      <body name="foot">
        <joint name="leg" type="slide" axis="0 0 -1" range="{lp.leg_min!r} {lp.leg_max!r}"
          solreflimit="{solref}"/>
        <inertial pos="0 0 0" mass="{q.foot_mass!r}" diaginertia="{fi!r} {fi!r} {fi!r}"/>
        <geom name="toe" type="sphere" size="{q.foot_radius!r}"
          friction="{q.foot_friction!r} 0.005 0.0001"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="thruster_front" site="thruster_front" gear="0 1 0 0 0 0" ctrlrange="{frange}"/>
    <general name="thruster_back" site="thruster_back" gear="0 1 0 0 0 0" ctrlrange="{frange}"/>
  </actuator>
</mujoco>
"""


def build_model(p: Sim3dParams | None = None) -> Any:
    """The compiled ``mujoco.MjModel`` of :func:`model_xml` (MujocoMissing without MuJoCo)."""
    mujoco = require_mujoco()
    return mujoco.MjModel.from_xml_string(model_xml(p))
