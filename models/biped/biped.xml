<mujoco model="walker_biped">
  <!--
    A 30 kg, 12-DoF position-controlled biped for DCM/LQG walking (Kasaei et al., IROS 2019).
    Single source of truth: MuJoCo loads scene.xml (which includes this file) and Pinocchio
    loads this file directly (pin.buildModelFromMJCF). Numbers are derived in README.md.
  -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <!-- The drives take joint impedance commands (a target, its velocity, stiffness, damping and
    a torque each tick, as torque-controlled drives with an inner impedance loop do): walker
    schedules the gains, the servos' kp and kv below being the full stiffness. -->
  <custom>
    <text name="walker.drive" data="impedance"/>
  </custom>

  <default>
    <default class="biped">
      <joint armature="0.2" damping="1" frictionloss="0"/>
      <position kp="50000" kv="2000" forcerange="-200 200" inheritrange="1"/>
      <default class="yaw">
        <joint axis="0 0 1"/>
        <position kp="10000" kv="300"/>
      </default>
      <default class="roll">
        <joint axis="1 0 0"/>
      </default>
      <default class="pitch">
        <joint axis="0 1 0"/>
      </default>
      <default class="ankle_pitch">
        <joint axis="0 1 0"/>
        <position kp="50000" kv="2000"/>
      </default>
      <default class="ankle_roll">
        <joint axis="1 0 0"/>
        <position kp="50000" kv="2000"/>
      </default>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" mass="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom contype="0" conaffinity="1" group="3" mass="0" density="0" condim="3"
          friction="1.0 0.02 0.01"/>
        <default class="foot">
          <geom type="box" size="0.1 0.0475 0.015" pos="0 0 -0.045" priority="1"
            solref="0.01 1" friction="1.0 0.02 0.01"/>
        </default>
      </default>
      <site group="5" size="0.01"/>
    </default>
  </default>

  <asset>
    <material name="body" rgba="0.75 0.75 0.78 1"/>
    <material name="joint" rgba="0.25 0.25 0.28 1"/>
    <material name="left" rgba="0.30 0.45 0.80 1"/>
    <material name="right" rgba="0.80 0.35 0.30 1"/>
  </asset>

  <worldbody>
    <body name="pelvis" pos="0 0 0.9198028402130" childclass="biped">
      <freejoint name="root"/>
      <!-- Pelvis, torso, head and arms are one rigid body: no waist joint. -->
      <inertial pos="-0.0287743 0 0.3388829" mass="19.0" diaginertia="0.6215 0.5300 0.1938"/>
      <geom class="visual" type="box" size="0.06 0.09 0.05" pos="0 0 0.02" material="joint"/>
      <geom class="visual" type="box" size="0.09 0.15 0.22" pos="0 0 0.33" material="body"/>
      <geom class="visual" type="sphere" size="0.09" pos="0 0 0.66" material="body"/>
      <geom class="visual" fromto="0 0.19 0.50 0 0.19 0.18" size="0.035" material="body"/>
      <geom class="visual" fromto="0 -0.19 0.50 0 -0.19 0.18" size="0.035" material="body"/>
      <geom name="torso_collision" class="collision" type="capsule" fromto="0 0 0.18 0 0 0.50"
        size="0.14"/>
      <geom name="head_collision" class="collision" type="sphere" size="0.09" pos="0 0 0.66"/>
      <site name="imu" pos="0 0 0.30"/>

      <body name="left_hip_yaw_link" pos="0 0.05 0">
        <joint name="left_hip_yaw" class="yaw" range="-0.6 0.6"/>
        <inertial pos="0 0 0.03" mass="0.3" diaginertia="0.0004 0.0004 0.0003"/>
        <geom class="visual" type="cylinder" size="0.03 0.02" pos="0 0 0.03" material="joint"/>
        <body name="left_hip_roll_link">
          <joint name="left_hip_roll" class="roll" range="-0.5 0.5"/>
          <inertial pos="0 0 0" mass="0.4" diaginertia="0.0005 0.0005 0.0005"/>
          <geom class="visual" type="cylinder" size="0.035 0.03" zaxis="1 0 0" material="joint"/>
          <body name="left_thigh">
            <joint name="left_hip_pitch" class="pitch" range="-1.8 0.6"/>
            <inertial pos="0 0 -0.2" mass="2.6" diaginertia="0.0455 0.0455 0.00325"/>
            <geom class="visual" type="cylinder" size="0.04 0.035" zaxis="0 1 0" material="joint"/>
            <geom class="visual" fromto="0 0 -0.03 0 0 -0.42" size="0.045" material="left"/>
            <geom name="left_thigh_collision" class="collision" type="capsule"
              fromto="0 0 -0.06 0 0 -0.39" size="0.045"/>
            <body name="left_shank" pos="0 0 -0.45">
              <joint name="left_knee" class="pitch" range="0 2.2"/>
              <inertial pos="0 0 -0.18" mass="1.5" diaginertia="0.0259 0.0259 0.0012"/>
              <geom class="visual" type="cylinder" size="0.035 0.035" zaxis="0 1 0"
                material="joint"/>
              <geom class="visual" fromto="0 0 -0.03 0 0 -0.42" size="0.035" material="left"/>
              <geom name="left_shank_collision" class="collision" type="capsule"
                fromto="0 0 -0.04 0 0 -0.36" size="0.035"/>
              <body name="left_ankle_link" pos="0 0 -0.45">
                <joint name="left_ankle_pitch" class="pitch" range="-1.0 0.8"/>
                <inertial pos="0 0 0" mass="0.1" diaginertia="0.0001 0.0001 0.0001"/>
                <geom class="visual" type="cylinder" size="0.025 0.03" zaxis="0 1 0"
                  material="joint"/>
                <body name="left_foot">
                  <joint name="left_ankle_roll" class="ankle_roll" range="-0.5 0.5"/>
                  <inertial pos="0 0 -0.04" mass="0.6" diaginertia="0.0004 0.00208 0.00232"/>
                  <geom class="visual" type="box" size="0.1 0.0475 0.015" pos="0 0 -0.045"
                    material="left"/>
                  <geom class="visual" type="cylinder" size="0.025 0.02" zaxis="1 0 0"
                    material="joint"/>
                  <geom name="left_foot_collision" class="foot"/>
                  <site name="left_ankle" pos="0 0 0"/>
                  <site name="left_sole" pos="0 0 -0.06"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="right_hip_yaw_link" pos="0 -0.05 0">
        <joint name="right_hip_yaw" class="yaw" range="-0.6 0.6"/>
        <inertial pos="0 0 0.03" mass="0.3" diaginertia="0.0004 0.0004 0.0003"/>
        <geom class="visual" type="cylinder" size="0.03 0.02" pos="0 0 0.03" material="joint"/>
        <body name="right_hip_roll_link">
          <joint name="right_hip_roll" class="roll" range="-0.5 0.5"/>
          <inertial pos="0 0 0" mass="0.4" diaginertia="0.0005 0.0005 0.0005"/>
          <geom class="visual" type="cylinder" size="0.035 0.03" zaxis="1 0 0" material="joint"/>
          <body name="right_thigh">
            <joint name="right_hip_pitch" class="pitch" range="-1.8 0.6"/>
            <inertial pos="0 0 -0.2" mass="2.6" diaginertia="0.0455 0.0455 0.00325"/>
            <geom class="visual" type="cylinder" size="0.04 0.035" zaxis="0 1 0" material="joint"/>
            <geom class="visual" fromto="0 0 -0.03 0 0 -0.42" size="0.045" material="right"/>
            <geom name="right_thigh_collision" class="collision" type="capsule"
              fromto="0 0 -0.06 0 0 -0.39" size="0.045"/>
            <body name="right_shank" pos="0 0 -0.45">
              <joint name="right_knee" class="pitch" range="0 2.2"/>
              <inertial pos="0 0 -0.18" mass="1.5" diaginertia="0.0259 0.0259 0.0012"/>
              <geom class="visual" type="cylinder" size="0.035 0.035" zaxis="0 1 0"
                material="joint"/>
              <geom class="visual" fromto="0 0 -0.03 0 0 -0.42" size="0.035" material="right"/>
              <geom name="right_shank_collision" class="collision" type="capsule"
                fromto="0 0 -0.04 0 0 -0.36" size="0.035"/>
              <body name="right_ankle_link" pos="0 0 -0.45">
                <joint name="right_ankle_pitch" class="pitch" range="-1.0 0.8"/>
                <inertial pos="0 0 0" mass="0.1" diaginertia="0.0001 0.0001 0.0001"/>
                <geom class="visual" type="cylinder" size="0.025 0.03" zaxis="0 1 0"
                  material="joint"/>
                <body name="right_foot">
                  <joint name="right_ankle_roll" class="ankle_roll" range="-0.5 0.5"/>
                  <inertial pos="0 0 -0.04" mass="0.6" diaginertia="0.0004 0.00208 0.00232"/>
                  <geom class="visual" type="box" size="0.1 0.0475 0.015" pos="0 0 -0.045"
                    material="right"/>
                  <geom class="visual" type="cylinder" size="0.025 0.02" zaxis="1 0 0"
                    material="joint"/>
                  <geom name="right_foot_collision" class="foot"/>
                  <site name="right_ankle" pos="0 0 0"/>
                  <site name="right_sole" pos="0 0 -0.06"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="left_hip_yaw" joint="left_hip_yaw" class="yaw"/>
    <position name="left_hip_roll" joint="left_hip_roll" class="roll"/>
    <position name="left_hip_pitch" joint="left_hip_pitch" class="pitch"/>
    <position name="left_knee" joint="left_knee" class="pitch"/>
    <position name="left_ankle_pitch" joint="left_ankle_pitch" class="ankle_pitch"/>
    <position name="left_ankle_roll" joint="left_ankle_roll" class="ankle_roll"/>
    <position name="right_hip_yaw" joint="right_hip_yaw" class="yaw"/>
    <position name="right_hip_roll" joint="right_hip_roll" class="roll"/>
    <position name="right_hip_pitch" joint="right_hip_pitch" class="pitch"/>
    <position name="right_knee" joint="right_knee" class="pitch"/>
    <position name="right_ankle_pitch" joint="right_ankle_pitch" class="ankle_pitch"/>
    <position name="right_ankle_roll" joint="right_ankle_roll" class="ankle_roll"/>
  </actuator>

  <sensor>
    <force name="left_foot_force" site="left_ankle"/>
    <torque name="left_foot_torque" site="left_ankle"/>
    <force name="right_foot_force" site="right_ankle"/>
    <torque name="right_foot_torque" site="right_ankle"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
  </sensor>

  <keyframe>
    <key name="home"
      qpos="0 0 0.9198028402130 1 0 0 0
            0 0 -0.3 0.6 -0.3 0
            0 0 -0.3 0.6 -0.3 0"
      ctrl="0 0 -0.3 0.6 -0.3 0
            0 0 -0.3 0.6 -0.3 0"/>
  </keyframe>
</mujoco>
