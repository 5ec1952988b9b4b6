<mujoco model="cassie_gains_gym">
  <compiler autolimits="true" angle="degree"/>
  <option timestep="0.0005" gravity="0 0 -9.81" integrator="implicitfast"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <default class="/">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="1" density="0" rgba="0.55 0.55 0.6 1"/>
      </default>
      <default class="body">
        <geom contype="1" conaffinity="0" condim="3" group="3" friction="1 0.02 0.001" density="0" rgba="0.9 0.3 0.3 0.3"/>
      </default>
      <default class="foot">
        <geom contype="1" conaffinity="0" condim="3" friction="1 0.02 0.001" density="0" rgba="0.2 0.2 0.25 1"/>
      </default>
    </default>
  </default>
  <asset>
    <texture name="grid" class="/" type="2d" builtin="checker" rgb1="0.8 0.8 0.8" rgb2="0.6 0.6 0.6" width="512" height="512"/>
    <material name="grid" class="/" texture="grid" texrepeat="8 8" reflectance="0"/>
    <texture name="sky" class="/" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.95 0.95 0.97" width="64" height="64"/>
  </asset>
  <worldbody>
    <light name="overhead" class="/" directional="true" pos="0 0 4" dir="0 0 -1"/>
    <geom name="floor" class="/" type="plane" contype="1" conaffinity="1" size="0 0 0.05" material="grid" friction="1 0.02 0.001"/>
    <body name="pelvis" pos="0 0 1.006">
      <inertial pos="0.05 0 0.03" mass="10.33" diaginertia="0.131277 0.0882354 0.111908"/>
      <freejoint name="pelvis"/>
      <geom name="pelvis_visual" class="visual" type="box" size="0.1 0.14 0.08" pos="0.03 0 0.04"/>
      <geom name="pelvis_collision" class="body" type="box" size="0.1 0.14 0.08" pos="0.03 0 0.04"/>
      <site name="imu" class="/" pos="0.03155 0 -0.07996" size="0.01"/>
      <camera name="track" class="/" fovy="40" pos="1.1 -2.3 -0.05" xyaxes="0.9021 0.4315 0 -0.0504 0.1054 0.9931" mode="trackcom"/>
      <body name="left_hip_roll" pos="0.021 0.135 0">
        <inertial pos="-0.03 0 -0.02" mass="1.82" diaginertia="0.00194133 0.00315467 0.00315467"/>
        <joint name="left_hip_roll" class="/" type="hinge" axis="1 0 0" limited="true" range="-15 22.5" armature="0.038125" damping="1"/>
        <geom name="left_hip_roll_visual" class="visual" type="capsule" size="0.04" fromto="0 0 0 -0.07 0 0" rgba="0.85 0.45 0.2 1"/>
        <body name="left_hip_yaw" pos="-0.07 0 0">
          <inertial pos="0 0 -0.045" mass="1.17" diaginertia="0.0012675 0.0012675 0.0009555"/>
          <joint name="left_hip_yaw" class="/" type="hinge" axis="0 0 1" limited="true" range="-22.5 22.5" armature="0.038125" damping="1"/>
          <geom name="left_hip_yaw_visual" class="visual" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.09" rgba="0.85 0.45 0.2 1"/>
          <body name="left_hip_pitch" pos="0 0 -0.09">
            <inertial pos="0 0 -0.06" mass="5.66" diaginertia="0.0256587 0.0256587 0.013584"/>
            <joint name="left_hip_pitch" class="/" type="hinge" axis="0 -1 0" limited="true" range="-50 80" armature="0.09344" damping="1"/>
            <geom name="left_thigh_visual" class="visual" type="capsule" size="0.05" fromto="0 0 0 0 0 -0.12" rgba="0.85 0.45 0.2 1"/>
            <geom name="left_thigh_collision" class="body" type="capsule" size="0.06" fromto="0 0 0 0 0 -0.12"/>
            <body name="left_knee" pos="0 0 -0.12">
              <inertial pos="0.03 0 -0.04" mass="0.95" diaginertia="0.000989583 0.000989583 0.000395833"/>
              <joint name="left_knee" class="/" type="hinge" axis="0 -1 0" limited="true" range="-164 -37" armature="0.09344" damping="1"/>
              <geom name="left_knee_visual" class="visual" type="capsule" size="0.02" fromto="0 0 0 0.04741 0 -0.06068" rgba="0.85 0.45 0.2 1"/>
              <body name="left_shin" pos="0.04741 0 -0.06068">
                <inertial pos="0 0 -0.2" mass="0.58" diaginertia="0.00901417 0.00901417 0.000154667"/>
                <joint name="left_shin" class="/" type="hinge" axis="0 -1 0" limited="true" stiffness="2300" range="-20 20" damping="4.6"/>
                <geom name="left_shin_visual" class="visual" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.43476" rgba="0.85 0.45 0.2 1"/>
                <geom name="left_shin_collision" class="body" type="capsule" size="0.03" fromto="0 0 0 0 0 -0.43476"/>
                <body name="left_tarsus" pos="0 0 -0.43476">
                  <inertial pos="0 0 -0.15" mass="1.03" diaginertia="0.0145659 0.0145659 0.000274667"/>
                  <joint name="left_tarsus" class="/" type="hinge" axis="0 -1 0" limited="true" range="50 170" armature="0.01" damping="0.1"/>
                  <geom name="left_tarsus_visual" class="visual" type="capsule" size="0.018" fromto="0 0 0 -0.04 0 -0.408" rgba="0.85 0.45 0.2 1"/>
                  <geom name="left_tarsus_collision" class="body" type="capsule" size="0.025" fromto="0 0 0 -0.0321943 0 -0.328382"/>
                  <body name="left_heel_spring" pos="-0.03 0 0.01">
                    <inertial pos="0 0 -0.05" mass="0.13" diaginertia="0.000112667 0.000112667 8.66667e-06"/>
                    <joint name="left_heel_spring" class="/" type="hinge" axis="0 -1 0" limited="true" stiffness="2000" range="-20 20" armature="0.01" damping="4"/>
                  </body>
                  <body name="left_foot" pos="-0.04 0 -0.408">
                    <inertial pos="0.0274561 0 -0.0230177" mass="0.15" diaginertia="2.25e-05 0.00025625 0.00025625"/>
                    <joint name="left_foot" class="/" type="hinge" axis="0 -1 0" limited="true" range="-140 -30" armature="0.01225" damping="1"/>
                    <geom name="left_foot_sole" class="foot" type="capsule" size="0.01" fromto="0.000788689 0 -0.0920058 0.0907315 0 0.0152802"/>
                    <site name="left_toe" class="/" pos="0.0907315 0 0.0152802" size="0.005"/>
                    <site name="left_heel" class="/" pos="0.000788689 0 -0.0920058" size="0.005"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_hip_roll" pos="0.021 -0.135 0">
        <inertial pos="-0.03 0 -0.02" mass="1.82" diaginertia="0.00194133 0.00315467 0.00315467"/>
        <joint name="right_hip_roll" class="/" type="hinge" axis="-1 0 0" limited="true" range="-15 22.5" armature="0.038125" damping="1"/>
        <geom name="right_hip_roll_visual" class="visual" type="capsule" size="0.04" fromto="0 0 0 -0.07 0 0" rgba="0.25 0.5 0.8 1"/>
        <body name="right_hip_yaw" pos="-0.07 0 0">
          <inertial pos="0 0 -0.045" mass="1.17" diaginertia="0.0012675 0.0012675 0.0009555"/>
          <joint name="right_hip_yaw" class="/" type="hinge" axis="0 0 -1" limited="true" range="-22.5 22.5" armature="0.038125" damping="1"/>
          <geom name="right_hip_yaw_visual" class="visual" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.09" rgba="0.25 0.5 0.8 1"/>
          <body name="right_hip_pitch" pos="0 0 -0.09">
            <inertial pos="0 0 -0.06" mass="5.66" diaginertia="0.0256587 0.0256587 0.013584"/>
            <joint name="right_hip_pitch" class="/" type="hinge" axis="0 -1 0" limited="true" range="-50 80" armature="0.09344" damping="1"/>
            <geom name="right_thigh_visual" class="visual" type="capsule" size="0.05" fromto="0 0 0 0 0 -0.12" rgba="0.25 0.5 0.8 1"/>
            <geom name="right_thigh_collision" class="body" type="capsule" size="0.06" fromto="0 0 0 0 0 -0.12"/>
            <body name="right_knee" pos="0 0 -0.12">
              <inertial pos="0.03 0 -0.04" mass="0.95" diaginertia="0.000989583 0.000989583 0.000395833"/>
              <joint name="right_knee" class="/" type="hinge" axis="0 -1 0" limited="true" range="-164 -37" armature="0.09344" damping="1"/>
              <geom name="right_knee_visual" class="visual" type="capsule" size="0.02" fromto="0 0 0 0.04741 0 -0.06068" rgba="0.25 0.5 0.8 1"/>
              <body name="right_shin" pos="0.04741 0 -0.06068">
                <inertial pos="0 0 -0.2" mass="0.58" diaginertia="0.00901417 0.00901417 0.000154667"/>
                <joint name="right_shin" class="/" type="hinge" axis="0 -1 0" limited="true" stiffness="2300" range="-20 20" damping="4.6"/>
                <geom name="right_shin_visual" class="visual" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.43476" rgba="0.25 0.5 0.8 1"/>
                <geom name="right_shin_collision" class="body" type="capsule" size="0.03" fromto="0 0 0 0 0 -0.43476"/>
                <body name="right_tarsus" pos="0 0 -0.43476">
                  <inertial pos="0 0 -0.15" mass="1.03" diaginertia="0.0145659 0.0145659 0.000274667"/>
                  <joint name="right_tarsus" class="/" type="hinge" axis="0 -1 0" limited="true" range="50 170" armature="0.01" damping="0.1"/>
                  <geom name="right_tarsus_visual" class="visual" type="capsule" size="0.018" fromto="0 0 0 -0.04 0 -0.408" rgba="0.25 0.5 0.8 1"/>
                  <geom name="right_tarsus_collision" class="body" type="capsule" size="0.025" fromto="0 0 0 -0.0321943 0 -0.328382"/>
                  <body name="right_heel_spring" pos="-0.03 0 0.01">
                    <inertial pos="0 0 -0.05" mass="0.13" diaginertia="0.000112667 0.000112667 8.66667e-06"/>
                    <joint name="right_heel_spring" class="/" type="hinge" axis="0 -1 0" limited="true" stiffness="2000" range="-20 20" armature="0.01" damping="4"/>
                  </body>
                  <body name="right_foot" pos="-0.04 0 -0.408">
                    <inertial pos="0.0274561 0 -0.0230177" mass="0.15" diaginertia="2.25e-05 0.00025625 0.00025625"/>
                    <joint name="right_foot" class="/" type="hinge" axis="0 -1 0" limited="true" range="-140 -30" armature="0.01225" damping="1"/>
                    <geom name="right_foot_sole" class="foot" type="capsule" size="0.01" fromto="0.000788689 0 -0.0920058 0.0907315 0 0.0152802"/>
                    <site name="right_toe" class="/" pos="0.0907315 0 0.0152802" size="0.005"/>
                    <site name="right_heel" class="/" pos="0.000788689 0 -0.0920058" size="0.005"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="left_achilles" class="/">
      <joint joint="left_knee" coef="1"/>
      <joint joint="left_shin" coef="1"/>
      <joint joint="left_tarsus" coef="1"/>
      <joint joint="left_heel_spring" coef="-1"/>
    </fixed>
    <fixed name="right_achilles" class="/">
      <joint joint="right_knee" coef="1"/>
      <joint joint="right_shin" coef="1"/>
      <joint joint="right_tarsus" coef="1"/>
      <joint joint="right_heel_spring" coef="-1"/>
    </fixed>
  </tendon>
  <equality>
    <tendon name="left_achilles_rod" class="/" solref="0.004 1" solimp="0.99 0.995 0.001" tendon1="left_achilles" polycoef="0.226892803 0 0 0 0"/>
    <tendon name="right_achilles_rod" class="/" solref="0.004 1" solimp="0.99 0.995 0.001" tendon1="right_achilles" polycoef="0.226892803 0 0 0 0"/>
  </equality>
  <actuator>
    <motor name="left_hip_roll_motor" class="/" ctrlrange="-4.5 4.5" ctrllimited="true" gear="25" joint="left_hip_roll"/>
    <motor name="left_hip_yaw_motor" class="/" ctrlrange="-4.5 4.5" ctrllimited="true" gear="25" joint="left_hip_yaw"/>
    <motor name="left_hip_pitch_motor" class="/" ctrlrange="-12.2 12.2" ctrllimited="true" gear="16" joint="left_hip_pitch"/>
    <motor name="left_knee_motor" class="/" ctrlrange="-12.2 12.2" ctrllimited="true" gear="16" joint="left_knee"/>
    <motor name="left_foot_motor" class="/" ctrlrange="-0.9 0.9" ctrllimited="true" gear="50" joint="left_foot"/>
    <motor name="right_hip_roll_motor" class="/" ctrlrange="-4.5 4.5" ctrllimited="true" gear="25" joint="right_hip_roll"/>
    <motor name="right_hip_yaw_motor" class="/" ctrlrange="-4.5 4.5" ctrllimited="true" gear="25" joint="right_hip_yaw"/>
    <motor name="right_hip_pitch_motor" class="/" ctrlrange="-12.2 12.2" ctrllimited="true" gear="16" joint="right_hip_pitch"/>
    <motor name="right_knee_motor" class="/" ctrlrange="-12.2 12.2" ctrllimited="true" gear="16" joint="right_knee"/>
    <motor name="right_foot_motor" class="/" ctrlrange="-0.9 0.9" ctrllimited="true" gear="50" joint="right_foot"/>
  </actuator>
  <sensor>
    <gyro name="pelvis_gyro" site="imu"/>
    <accelerometer name="pelvis_accelerometer" site="imu"/>
    <framequat name="pelvis_orientation" objtype="site" objname="imu"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="0 0 1.006 1 0 0 0 0 0 0.497 -1.2 0 1.426892803 0 -1.597 0 0 0.497 -1.2 0 1.426892803 0 -1.597"/>
  </keyframe>
</mujoco>
