<mujoco model="amber3m">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" />
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81" />
  <default>
    <geom contype="2" conaffinity="1" condim="3" friction="0.6 0.005 0.0001" solref="0.002 1" solimp="0.95 0.99 0.001" />
    <joint armature="0" damping="0" />
  </default>
  <visual>
    <global offwidth="640" offheight="480" />
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.82 0.84 0.86" rgb2="0.7 0.72 0.75" />
    <material name="grid" texture="grid" texrepeat="8 8" />
    <texture name="sky" type="skybox" builtin="gradient" width="64" height="64" rgb1="0.55 0.7 0.85" rgb2="0.95 0.95 0.97" />
  </asset>
  <worldbody>
    <light pos="0 -2 3" dir="0 0.6 -1" directional="true" />
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="1" friction="0.6 0.005 0.0001" />
    <body name="torso" pos="0 0 0">
      <camera name="side" mode="trackcom" pos="0 -2.3 -0.25" xyaxes="1 0 0 0 0 1" /> <!-- issue 15: 0.25 m lower (visual only; was 0 -2.3 0.0) -->
      <joint name="x" type="slide" axis="1 0 0" />
      <joint name="z" type="slide" axis="0 0 1" />
      <joint name="pitch" type="hinge" axis="0 1 0" />
      <inertial pos="0 0 0.28507" mass="13" diaginertia="0.194 0.194 0.194" />
      <geom name="torso" type="capsule" size="0.04" fromto="0 0 0.06 0 0 0.4999" rgba="0.55 0.6 0.7 1" />
      <site name="hip" pos="0 0 0" size="0.01" />
      <body name="left_thigh" pos="0 0.07 0">
        <joint name="left_hip" type="hinge" axis="0 1 0" range="-1.6 1.6" armature="0.4263186338" actuatorfrcrange="-22 22" />
        <inertial pos="0 0 -0.1494" mass="3.4261" diaginertia="0.0389 0.0389 0.0389" />
        <geom name="left_thigh" type="capsule" size="0.025" fromto="0 0 -0.03 0 0 -0.4064" rgba="0.85 0.45 0.2 1" />
        <body name="left_shank" pos="0 0 -0.4064">
          <joint name="left_knee" type="hinge" axis="0 1 0" range="0 1.5" armature="0.4263186338" actuatorfrcrange="-22 22" />
          <inertial pos="0 0 -0.171885" mass="0.85216" diaginertia="0.019286 0.019286 0.019286" />
          <geom name="left_shank" type="capsule" size="0.012" fromto="0 0 -0.03 0 0 -0.4067" rgba="0.85 0.45 0.2 1" />
          <geom name="left_foot" type="sphere" size="0.015" pos="0 0 -0.4667" rgba="0.15 0.15 0.15 1" />
          <site name="left_foot" pos="0 0 -0.4667" size="0.005" />
        </body>
      </body>
      <body name="right_thigh" pos="0 -0.07 0">
        <joint name="right_hip" type="hinge" axis="0 1 0" range="-1.6 1.6" armature="0.4263186338" actuatorfrcrange="-22 22" />
        <inertial pos="0 0 -0.1494" mass="3.4261" diaginertia="0.0389 0.0389 0.0389" />
        <geom name="right_thigh" type="capsule" size="0.025" fromto="0 0 -0.03 0 0 -0.4064" rgba="0.25 0.5 0.8 1" />
        <body name="right_shank" pos="0 0 -0.4064">
          <joint name="right_knee" type="hinge" axis="0 1 0" range="0 1.5" armature="0.4263186338" actuatorfrcrange="-22 22" />
          <inertial pos="0 0 -0.171885" mass="0.85216" diaginertia="0.019286 0.019286 0.019286" />
          <geom name="right_shank" type="capsule" size="0.012" fromto="0 0 -0.03 0 0 -0.4067" rgba="0.25 0.5 0.8 1" />
          <geom name="right_foot" type="sphere" size="0.015" pos="0 0 -0.4667" rgba="0.15 0.15 0.15 1" />
          <site name="right_foot" pos="0 0 -0.4667" size="0.005" />
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="left_hip" joint="left_hip" gear="1" ctrlrange="-22 22" />
    <motor name="left_knee" joint="left_knee" gear="1" ctrlrange="-22 22" />
    <motor name="right_hip" joint="right_hip" gear="1" ctrlrange="-22 22" />
    <motor name="right_knee" joint="right_knee" gear="1" ctrlrange="-22 22" />
  </actuator>
</mujoco>
