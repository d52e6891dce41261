<!--
  1-DOF coupled object of Gomi & Kawato (1993), Fig. 2:  M x'' + B x' + K x = u.

  Units: SI (m, kg, s, N). Angles in radians.
  The cart (controlled object) and the manipulated object are one rigid "coupled object":
    M  mass of the coupled object        body `payload` <inertial mass>    [kg]
    B  viscosity                          joint `slide` damping             [N s/m]
    K  stiffness, spring anchored at x=0  joint `slide` stiffness, springref 0 [N/m]
  The values below are object alpha of Fig. 6 (M=1, B=2, K=8); `manip.plant` sets any
  payload at run time. u is the motor `push` [N], unbounded (the paper gives no limit).
  Timestep 2 ms is the paper's sampling period (Section 4.1). Euler integration with the
  implicit-damping option off (`eulerdamp="disable"`), so that the acceleration MuJoCo
  reports satisfies M x'' + B x' + K x = u exactly in every step. Auto-reset is off: manip
  checks each batch member itself, so one diverging member never resets the others.
  The geoms are visual only (mass 0, no contacts); all mass is in the explicit inertial.
-->
<mujoco model="cart">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler" gravity="0 0 0">
    <flag eulerdamp="disable" contact="disable" autoreset="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="0" offsamples="0"/>
  </visual>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" mass="0"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0 -2 3" dir="0 0.5 -1" directional="true"/>
    <camera name="side" pos="0 -5 0.6" xyaxes="1 0 0 0 0.12 1" fovy="45"/>
    <geom name="rail" class="visual" type="box" size="3 0.02 0.01" pos="0 0 -0.12" rgba="0.5 0.5 0.5 1"/>
    <geom name="anchor" class="visual" type="box" size="0.02 0.1 0.15" pos="0 0 0" rgba="0.3 0.3 0.3 0.4"/>
    <body name="payload">
      <joint name="slide" type="slide" axis="1 0 0" damping="2" stiffness="8" springref="0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <geom name="payload_box" class="visual" type="box" size="0.15 0.1 0.1" rgba="0.85 0.3 0.2 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="push" joint="slide" gear="1"/>
  </actuator>
</mujoco>
