<!-- Tabletop scene for every table task. Objects a task does not use are parked
     on the floor far behind the robot, out of the camera's view. Markers are mocap bodies without
     collisions, placed by the task at reset. -->
<mujoco model="neon_g1_table">
  <include file="g1.xml"/>
  <include file="scene_common.xml"/>
  <worldbody>
    <!-- what the evaluation videos look at: the table and both hands (camera table_view) -->
    <body name="table_focus" pos="0.22 0 0.8"/>
    <camera name="table_view" mode="targetbody" target="table_focus" pos="1.05 -0.55 1.6" fovy="48"/>
    <body name="table" pos="0.5 0 0.375">
      <geom name="table" type="box" size="0.3 0.5 0.375" material="table" contype="1" conaffinity="3" friction="0.6 0.005 0.0001"/>
    </body>
    <body name="block_red" pos="-2 -0.5 0.03">
      <freejoint/>
      <geom type="box" size="0.025 0.025 0.025" mass="0.15" rgba="0.85 0.12 0.1 1" contype="1" conaffinity="3" friction="0.6 0.005 0.0001"/>
    </body>
    <body name="block_green" pos="-2 0 0.03">
      <freejoint/>
      <geom type="box" size="0.025 0.025 0.025" mass="0.15" rgba="0.1 0.7 0.2 1" contype="1" conaffinity="3" friction="0.6 0.005 0.0001"/>
    </body>
    <body name="block_blue" pos="-2 0.5 0.03">
      <freejoint/>
      <geom type="box" size="0.025 0.025 0.025" mass="0.15" rgba="0.12 0.3 0.9 1" contype="1" conaffinity="3" friction="0.6 0.005 0.0001"/>
    </body>
    <body name="can_yellow" pos="-6 1 0.03">
      <freejoint/>
      <geom type="cylinder" size="0.025 0.03" mass="0.15" rgba="0.95 0.8 0.1 1" contype="1" conaffinity="3" friction="0.6 0.005 0.0001"/>
    </body>
    <body name="box" pos="-2.5 0 0.07">
      <freejoint/>
      <geom name="box" type="box" size="0.06 0.1 0.06" mass="0.3" rgba="0.9 0.75 0.2 1" contype="1" conaffinity="3" friction="1.5 0.02 0.001"/>
    </body>
    <body name="marker" mocap="true" pos="-2 1 0.02">
      <geom type="sphere" size="0.02" rgba="0.95 0.1 0.1 1" contype="0" conaffinity="0"/>
    </body>
    <body name="line" mocap="true" pos="-2 -1.5 0.001">
      <geom type="box" size="0.012 0.32 0.001" rgba="0.95 0.95 0.95 1" contype="0" conaffinity="0"/>
    </body>
    <body name="goal" mocap="true" pos="-2 -1 0.001">
      <geom type="cylinder" size="0.06 0.001" rgba="0.95 0.95 0.95 1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
