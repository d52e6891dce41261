<!--
  Scene for rendering the cart (models/cart.xml) in videos, in the way MuJoCo Menagerie ships
  scene.xml beside a model: it includes the physics model unchanged and adds only what a viewer
  needs. Nothing here has mass, joints or contacts, so the dynamics are those of cart.xml.

  Units: SI (m). The floor lies just below the rail (z = -0.13 m) in light grey; manip.video
  draws a grid of 0.5 m squares on it, so positions can be read off the video (a texture or a
  skybox halved the CPU renderer's frame rate). A light backdrop 5.5 m behind the rail is the
  background. The wall at the left
  end of the rail (x = -3.24 m, the left edge of the default view; manip.video moves it there
  when a run goes further) is where the video draws the payload's spring and damper from. The
  spring of cart.xml is anchored at x = 0 (K x with springref 0); a linear spring from the wall
  with its rest length at x = 0 exerts the same force. Floor and lighting after Menagerie's
  scene files.
-->
<mujoco model="cart_scene">
  <include file="../cart.xml"/>

  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
  </visual>

  <asset>
    <material name="floor" rgba="0.88 0.89 0.9 1" specular="0" shininess="0"/>
    <material name="wall" rgba="0.45 0.47 0.52 1" specular="0"/>
    <material name="backdrop" rgba="0.94 0.95 0.97 1" specular="0" shininess="0"/>
  </asset>

  <worldbody>
    <geom name="floor" class="visual" type="plane" size="12 8 1" pos="0 -2 -0.13" material="floor"/>
    <geom name="wall" class="visual" type="box" size="0.05 0.3 0.35" pos="-3.24 0 0.22" material="wall"/>
    <geom name="backdrop" class="visual" type="box" size="40 0.01 12" pos="0 5.5 0" material="backdrop"/>
  </worldbody>
</mujoco>
