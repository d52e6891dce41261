<!--
  Scene for rendering the two-link arm (models/two_link_arm.xml) in videos, in the way MuJoCo
  Menagerie ships scene.xml beside a model: it includes the physics model unchanged and adds
  only what a viewer needs. Nothing here has mass, joints or contacts, so the dynamics are
  those of two_link_arm.xml.

  Units: SI (m). The arm moves in the x-y plane at z = 0, seen from above. The floor lies
  below it (z = -0.05 m) in light grey; manip.video draws a grid of 0.1 m squares on it, so
  positions can be read off the video (a texture halved the CPU renderer's frame rate). The
  payload's spring and damper act along Cartesian x only, anchored at x = 0: the rail
  `anchor_rail` (the line x = 0) is where the video draws them from, level with the tip.
  Light floor and lighting after Menagerie's scene files.
-->
<mujoco model="arm_scene">
  <include file="../two_link_arm.xml"/>

  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <material name="floor" rgba="0.88 0.89 0.9 1" specular="0" shininess="0"/>
    <material name="anchor_rail" rgba="0.45 0.47 0.52 1" specular="0"/>
  </asset>

  <worldbody>
    <geom name="floor" class="visual" type="plane" size="2.5 1.5 0.5" pos="0 0 -0.05" material="floor"/>
    <geom name="anchor_rail" class="visual" type="box" size="0.008 0.8 0.004" pos="0 0 -0.02" material="anchor_rail"/>
  </worldbody>
</mujoco>
