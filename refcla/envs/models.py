"""MJCF models of the cart-pole systems behind Gym's InvertedPendulum and InvertedDoublePendulum.

The paper (Sec. III-A) ran DDPG on OpenAI Gym's MuJoCo ``InvertedPendulum`` and
``InvertedDoublePendulum`` (the ``-v2`` era; Gymnasium ships the same models for
``-v4`` and ``-v5``). refcla runs on dm_control, so the two models are written here
again as MJCF text. Every *physical* number is a published fact of those models and
carries over unchanged; see ``docs/environments.md`` for the parameter tables and the
public source.

Both systems are a cart on a horizontal slider (the actuated degree of freedom)
carrying hinged capsule poles. Generalized coordinates::

    inverted pendulum         qpos = [x, theta]          qvel = [x', theta']
    inverted double pendulum  qpos = [x, theta1, theta2] qvel = [x', theta1', theta2']

The motor applies a horizontal force ``gear * ctrl`` to the cart, with ``ctrl``
clamped by MuJoCo to ``ctrlrange`` (``ctrllimited``). No geom collides with anything
(``contype=0``), so the only constraints are the joint limits: the slider at ``|x| = 1``
(with a 0.01 margin in the double pendulum) and, in the single pendulum, the hinge at
+-90 degrees.

Parameters that are not physics are left out: Gym's ``<size nstack>`` (memory only)
and the double pendulum's ``<custom><numeric name="frame_skip" data="2">`` (never read
by Gym, whose environment steps 5 frames). Colours are kept only so that renders look
familiar.

The quaternion ``0.707 0 0.707 0`` (a rotation of 90 degrees about y, which lays the
rail and cart capsules along x) is written with the same digits as the public models,
so that MuJoCo's normalisation gives bit-identical frames.
"""

from __future__ import annotations

from dm_control import mujoco as dm_mujoco

__all__ = [
    "INVERTED_PENDULUM_XML",
    "INVERTED_DOUBLE_PENDULUM_XML",
    "INVERTED_PENDULUM_FRAME_SKIP",
    "INVERTED_DOUBLE_PENDULUM_FRAME_SKIP",
    "make_physics",
]

#: Control steps of the single pendulum repeat the action for 2 physics steps of 0.02 s.
INVERTED_PENDULUM_FRAME_SKIP = 2
#: Control steps of the double pendulum repeat the action for 5 physics steps of 0.01 s.
INVERTED_DOUBLE_PENDULUM_FRAME_SKIP = 5

INVERTED_PENDULUM_XML = """\
<mujoco model="refcla_inverted_pendulum">
  <!-- Cart and one pole. Physical parameters: Gym/Gymnasium InvertedPendulum (v2-v5). -->
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.02" integrator="RK4" gravity="0 0 -9.81"/>

  <default>
    <!-- Both joints are limited, damped by 1, without armature. -->
    <joint limited="true" damping="1" armature="0"/>
    <!-- Geoms never collide; masses follow from the default density 1000. -->
    <geom contype="0" friction="1 0.1 0.1" rgba="0.7 0.7 0 1"/>
  </default>

  <worldbody>
    <geom name="rail" type="capsule" size="0.02 1" quat="0.707 0 0.707 0"
          rgba="0.3 0.3 0.7 1"/>
    <body name="cart">
      <joint name="slider" type="slide" axis="1 0 0" range="-1 1"/>
      <geom name="cart" type="capsule" size="0.1 0.1" quat="0.707 0 0.707 0"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0" range="-90 90"/>
        <!-- The pole leans 1 mm along x over its 0.6 m: the upright pose is not an
             exact equilibrium. -->
        <geom name="cpole" type="capsule" size="0.049" fromto="0 0 0 0.001 0 0.6"
              rgba="0 0.7 0.7 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="slide" joint="slider" gear="100" ctrllimited="true" ctrlrange="-3 3"/>
  </actuator>
</mujoco>
"""

INVERTED_DOUBLE_PENDULUM_XML = """\
<mujoco model="refcla_inverted_double_pendulum">
  <!-- Cart and two poles. Physical parameters: Gym/Gymnasium InvertedDoublePendulum
       (v2-v5). -->
  <compiler angle="degree" inertiafromgeom="true"/>
  <!-- The tiny x component of gravity is part of the public model. -->
  <option timestep="0.01" integrator="RK4" gravity="1e-5 0 -9.81"/>

  <default>
    <joint damping="0.05"/>
    <geom contype="0" friction="1 0.1 0.1" rgba="0.7 0.7 0 1"/>
  </default>

  <worldbody>
    <geom name="floor" type="plane" pos="0 0 -3" size="40 40 40" rgba="0.8 0.9 0.8 1"/>
    <geom name="rail" type="capsule" size="0.02 1" quat="0.707 0 0.707 0"
          rgba="0.3 0.3 0.7 1"/>
    <body name="cart">
      <!-- Only the slider is limited; its limit engages 0.01 before |x| = 1. -->
      <joint name="slider" type="slide" axis="1 0 0" limited="true" range="-1 1"
             margin="0.01"/>
      <geom name="cart" type="capsule" size="0.1 0.1" quat="0.707 0 0.707 0"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom name="cpole" type="capsule" size="0.045" fromto="0 0 0 0 0 0.6"
              rgba="0 0.7 0.7 1"/>
        <body name="pole2" pos="0 0 0.6">
          <joint name="hinge2" type="hinge" axis="0 1 0"/>
          <geom name="cpole2" type="capsule" size="0.045" fromto="0 0 0 0 0 0.6"
                rgba="0 0.7 0.7 1"/>
          <!-- The tip: 1.2 above the rail when both poles stand upright. -->
          <site name="tip" pos="0 0 0.6" size="0.01 0.01"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="slide" joint="slider" gear="500" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""

_MODELS = {
    "inverted_pendulum": INVERTED_PENDULUM_XML,
    "inverted_double_pendulum": INVERTED_DOUBLE_PENDULUM_XML,
}


def make_physics(name: str) -> dm_mujoco.Physics:
    """Compile the MJCF model of task ``name`` into a fresh dm_control ``Physics``.

    ``name`` is ``"inverted_pendulum"`` or ``"inverted_double_pendulum"``.
    """
    try:
        xml = _MODELS[name]
    except KeyError:
        raise ValueError(f"name must be one of {sorted(_MODELS)}, got {name!r}") from None
    return dm_mujoco.Physics.from_xml_string(xml)
