<!--
  Planar two-link manipulator holding an object at its tip: Gomi & Kawato (1993), Fig. 15,
  eqn 10:  tau = J^T (M x'' + B x' + K x) + tau_idm,
           M = diag(M, M),  B = diag(B, 0),  K = diag(K, 0)   (Cartesian x, y).

  Units: SI (m, kg, s, rad, N, N m). The arm moves in the world x-y plane; both hinges turn
  about +z; theta1 is measured from +x, theta2 from link 1 (counter-clockwise positive), so
  the tip is at (l1 cos t1 + l2 cos(t1+t2), l1 sin t1 + l2 sin(t1+t2)). No gravity in the plane
  (gravity is off), no joint damping, no armature, no limits, no contacts.

  The paper gives no arm dimensions. Ours are those of an adult human arm, from the segment
  proportions of Winter, Biomechanics and Motor Control of Human Movement (2009), Table 4.1,
  for a 70 kg body:
    link 1 (upper arm):       l1 = 0.30 m, m1 = 0.028*70 = 1.96 kg, com 0.436*l1 = 0.1308 m,
                              Izz = m1 (0.322 l1)^2 = 0.01829 kg m^2
    link 2 (forearm + hand):  l2 = 0.35 m, m2 = 0.022*70 = 1.54 kg, com 0.682*l2 = 0.2387 m,
                              Izz = m2 (0.468 l2)^2 = 0.04132 kg m^2
  l1 != l2 on purpose, so that any l1/l2 mix-up in the Psi equations shows in `manip verify`.

  Payload (the manipulated object), exact in forward and inverse dynamics:
    M  mass at the tip, acting in x and y: body `payload`, explicit inertial, no rotational
       inertia (a point mass)                                                    [kg]
    B, K viscosity and stiffness along Cartesian x only, spring anchored at x = 0: the
       actuator `payload_spring`, length = x of site `tip` in the frame of world site
       `origin`; force = -K x - B x' (gainprm 0, affine bias "0 -K -B")         [N s/m, N/m]
  `payload_spring` is part of the plant, not of the action space: its ctrl is never used.
  An object with shape (issue 31) is set at run time, not here: `payload`'s frame is link 2's frame
  moved to the tip (x along link 2), and manip.physics.plant writes its centre of mass (cx, cy, 0) [m]
  (body_ipos) and inertia (I_com/2, I_com/2, I_com) [kg m^2] (body_inertia, a flat disc: only Izz acts
  in the plane, but the compiler's A + B >= C must hold) before mj_setConst.
  The values below are object alpha of Fig. 6 (M=1, B=2, K=8); `manip.plant` sets any
  payload at run time. Motors `shoulder` and `elbow` apply joint torques [N m], unbounded.
  Timestep 2 ms, Euler integration, eulerdamp and auto-reset off, as for the cart.
-->
<mujoco model="two_link_arm">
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
    <joint type="hinge" axis="0 0 1" damping="0" armature="0"/>
  </default>

  <worldbody>
    <light name="key" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <camera name="top" pos="0.15 0.15 1.6" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <site name="origin" pos="0 0 0" size="0.01" rgba="0.3 0.3 0.3 1"/>
    <geom name="spring_anchor" class="visual" type="box" size="0.004 0.7 0.001" pos="0 0 -0.03" rgba="0.3 0.3 0.3 0.4"/>
    <body name="link1">
      <joint name="shoulder"/>
      <inertial pos="0.1308 0 0" mass="1.96" diaginertia="0.001829 0.01829 0.01829"/>
      <geom name="link1_geom" class="visual" type="capsule" fromto="0 0 0 0.30 0 0" size="0.025" rgba="0.6 0.6 0.65 1"/>
      <body name="link2" pos="0.30 0 0">
        <joint name="elbow"/>
        <inertial pos="0.2387 0 0" mass="1.54" diaginertia="0.004132 0.04132 0.04132"/>
        <geom name="link2_geom" class="visual" type="capsule" fromto="0 0 0 0.35 0 0" size="0.02" rgba="0.6 0.6 0.65 1"/>
        <site name="tip" pos="0.35 0 0" size="0.01"/>
        <body name="payload" pos="0.35 0 0">
          <inertial pos="0 0 0" mass="1" diaginertia="0 0 0"/>
          <geom name="payload_ball" class="visual" type="sphere" size="0.045" rgba="0.85 0.3 0.2 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder" joint="shoulder" gear="1"/>
    <motor name="elbow" joint="elbow" gear="1"/>
    <general name="payload_spring" site="tip" refsite="origin" gear="1 0 0 0 0 0"
             gainprm="0" biastype="affine" biasprm="0 -8 -2"/>
  </actuator>
</mujoco>
