<mujoco model="amber3m">
  <compiler autolimits="true" angle="radian" inertiafromgeom="false"/>
  <option timestep="0.0005" gravity="0 0 -9.81" integrator="implicitfast"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <default class="/">
      <joint armature="0" damping="0"/>
      <geom condim="3" solref="0.002 1" solimp="0.95 0.99 0.001"/>
      <default class="collision">
        <geom contype="2" conaffinity="1" friction="0.6 0.005 0.0001"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="1"/>
      </default>
    </default>
  </default>
  <asset>
    <texture name="grid" class="/" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.7 0.72 0.75" width="256" height="256"/>
    <material name="grid" class="/" texture="grid" texrepeat="8 8"/>
    <texture name="sky" class="/" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.95 0.95 0.97" width="64" height="64"/>
  </asset>
  <worldbody>
    <light name="light" class="/" directional="true" pos="0 -2 3" dir="0 0.6 -1"/>
    <geom name="floor" class="/" type="plane" contype="1" conaffinity="1" size="0 0 0.05" material="grid" friction="0.6 0.005 0.0001"/>
    <body name="torso" pos="0 0 0">
      <camera name="side" class="/" pos="0 -2.3 -0.25" xyaxes="1 0 0 0 0 1" mode="trackcom"/>
      <joint name="x" class="/" type="slide" axis="1 0 0"/>
      <joint name="z" class="/" type="slide" axis="0 0 1"/>
      <joint name="pitch" class="/" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.28507" mass="13" diaginertia="0.194 0.194 0.194"/>
      <geom name="torso" class="collision" type="capsule" size="0.04" fromto="0 0 0.06 0 0 0.4999" rgba="0.55 0.6 0.7 1"/>
      <site name="hip" class="/" pos="0 0 0" size="0.01"/>
      <body name="left_thigh" pos="0 0.07 0">
        <joint name="left_hip" class="/" type="hinge" axis="0 1 0" range="-1.6 1.6" actuatorfrcrange="-22 22" armature="0.4263186338"/>
        <inertial pos="0 0 -0.1494" mass="3.4261" diaginertia="0.0389 0.0389 0.0389"/>
        <geom name="left_thigh" class="collision" type="capsule" size="0.025" fromto="0 0 -0.03 0 0 -0.4064" rgba="0.85 0.45 0.2 1"/>
        <body name="left_shank" pos="0 0 -0.4064">
          <joint name="left_knee" class="/" type="hinge" axis="0 1 0" range="0 1.5" actuatorfrcrange="-22 22" armature="0.4263186338"/>
          <inertial pos="0 0 -0.171885" mass="0.85216" diaginertia="0.019286 0.019286 0.019286"/>
          <geom name="left_shank" class="collision" type="capsule" size="0.012" fromto="0 0 -0.03 0 0 -0.4067" rgba="0.85 0.45 0.2 1"/>
          <geom name="left_foot" class="collision" type="sphere" size="0.015" pos="0 0 -0.4667" rgba="0.15 0.15 0.15 1"/>
          <site name="left_foot" class="/" pos="0 0 -0.4667" size="0.005"/>
        </body>
      </body>
      <body name="right_thigh" pos="0 -0.07 0">
        <joint name="right_hip" class="/" type="hinge" axis="0 1 0" range="-1.6 1.6" actuatorfrcrange="-22 22" armature="0.4263186338"/>
        <inertial pos="0 0 -0.1494" mass="3.4261" diaginertia="0.0389 0.0389 0.0389"/>
        <geom name="right_thigh" class="collision" type="capsule" size="0.025" fromto="0 0 -0.03 0 0 -0.4064" rgba="0.25 0.5 0.8 1"/>
        <body name="right_shank" pos="0 0 -0.4064">
          <joint name="right_knee" class="/" type="hinge" axis="0 1 0" range="0 1.5" actuatorfrcrange="-22 22" armature="0.4263186338"/>
          <inertial pos="0 0 -0.171885" mass="0.85216" diaginertia="0.019286 0.019286 0.019286"/>
          <geom name="right_shank" class="collision" type="capsule" size="0.012" fromto="0 0 -0.03 0 0 -0.4067" rgba="0.25 0.5 0.8 1"/>
          <geom name="right_foot" class="collision" type="sphere" size="0.015" pos="0 0 -0.4667" rgba="0.15 0.15 0.15 1"/>
          <site name="right_foot" class="/" pos="0 0 -0.4667" size="0.005"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="left_hip" class="/" ctrlrange="-22 22" gear="1" joint="left_hip"/>
    <motor name="left_knee" class="/" ctrlrange="-22 22" gear="1" joint="left_knee"/>
    <motor name="right_hip" class="/" ctrlrange="-22 22" gear="1" joint="right_hip"/>
    <motor name="right_knee" class="/" ctrlrange="-22 22" gear="1" joint="right_knee"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.8783430561 0 -0.160437662 0.3 -0.160437662 0.3"/>
  </keyframe>
</mujoco>
