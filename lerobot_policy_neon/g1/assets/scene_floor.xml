<!-- Open floor for walk_to: a flat marker on the floor the robot must reach. -->
<mujoco model="neon_g1_floor">
  <include file="g1.xml"/>
  <include file="scene_common.xml"/>
  <worldbody>
    <body name="goal" mocap="true" pos="1.5 0 0.002">
      <geom type="cylinder" size="0.15 0.002" rgba="0.95 0.3 0.1 1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
