<!-- Floor, lights and look shared by every Neon scene (included by scene_*.xml). -->
<mujoco model="neon_common">
  <visual>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="1024"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.34 0.36" rgb2="0.26 0.28 0.3" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="6 6" reflectance="0"/>
    <material name="table" rgba="0.55 0.42 0.3 1"/>
  </asset>
  <worldbody>
    <light name="key" pos="1.2 -0.6 3" dir="-0.3 0.2 -1" directional="true" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <camera name="overview" mode="targetbody" target="torso_link" pos="1.7 1.2 1.6" fovy="50"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="1" conaffinity="3"/>
  </worldbody>
</mujoco>
