<mujoco model="walker_humanoid">
  <!--
    A 34 kg, 25-DoF humanoid with soft position servos: legs of 6 joints (hips pitch-roll-yaw,
    a knee whose axis sits 15 mm behind the hip-ankle line, ankle pitch-roll), a waist yaw joint,
    two 3-joint arms and a head yaw joint. Capsule soles that touch the floor only through the
    explicit <pair>s of scene.xml. MuJoCo loads scene.xml, Pinocchio this file. README.md derives
    the numbers.
  -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="humanoid">
      <joint armature="0.02" damping="0.5" frictionloss="0.05"/>
      <position kp="200" kv="4" forcerange="-80 80" inheritrange="1"/>
      <default class="hip_yaw">
        <joint axis="0 0 1"/>
        <position kp="75" kv="2" forcerange="-40 40"/>
      </default>
      <default class="pitch">
        <joint axis="0 1 0"/>
      </default>
      <default class="roll">
        <joint axis="1 0 0"/>
      </default>
      <default class="ankle">
        <joint armature="0.01" damping="0.3"/>
        <position kp="40" kv="1.5" forcerange="-45 45"/>
        <default class="ankle_pitch">
          <joint axis="0 1 0"/>
        </default>
        <default class="ankle_roll">
          <joint axis="1 0 0"/>
        </default>
      </default>
      <default class="waist">
        <joint axis="0 0 1" armature="0.03"/>
        <position kp="120" kv="3" forcerange="-60 60"/>
      </default>
      <default class="arm">
        <joint armature="0.01" damping="0.3"/>
        <position kp="40" kv="1" forcerange="-25 25"/>
      </default>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" mass="0" density="0"/>
      </default>
      <default class="collision">
        <geom contype="0" conaffinity="0" group="3" mass="0" density="0"/>
        <default class="sole">
          <geom type="capsule" size="0.012" priority="1"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="shell" rgba="0.85 0.86 0.88 1"/>
    <material name="dark" rgba="0.2 0.22 0.25 1"/>
    <material name="left" rgba="0.25 0.55 0.65 1"/>
    <material name="right" rgba="0.85 0.5 0.25 1"/>
  </asset>

  <worldbody>
    <body name="pelvis" pos="0 0 0.61747670691" childclass="humanoid">
      <freejoint name="floating_base"/>
      <inertial pos="0 0 0.01" mass="6" diaginertia="0.035 0.02 0.04"/>
      <geom class="visual" type="box" size="0.06 0.1 0.045" material="dark"/>
      <geom name="pelvis_collision" class="collision" type="box" size="0.06 0.1 0.045"/>

      <body name="left_hip_pitch_link" pos="0 0.06 -0.04">
        <joint name="left_hip_pitch" class="pitch" range="-1.6 0.8"/>
        <inertial pos="0 0 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <geom class="visual" type="cylinder" size="0.03 0.025" zaxis="0 1 0" material="dark"/>
        <body name="left_hip_roll_link">
          <joint name="left_hip_roll" class="roll" range="-0.4 0.6"/>
          <inertial pos="0 0 -0.01" mass="0.5" diaginertia="0.0005 0.0005 0.0004"/>
          <geom class="visual" type="cylinder" size="0.03 0.025" zaxis="1 0 0" material="dark"/>
          <body name="left_thigh" pos="0 0 -0.02">
            <joint name="left_hip_yaw" class="hip_yaw" range="-0.7 0.7"/>
            <inertial pos="-0.005 0 -0.11" mass="2.5" diaginertia="0.017 0.017 0.0025"/>
            <geom class="visual" fromto="0 0 0 -0.015 0 -0.26" size="0.04" material="left"/>
            <geom name="left_thigh_collision" class="collision" type="capsule"
              fromto="0 0 -0.03 -0.012 0 -0.22" size="0.04"/>
            <body name="left_shank" pos="-0.015 0 -0.26">
              <joint name="left_knee" class="pitch" range="0 2.2"/>
              <inertial pos="0.007 0 -0.12" mass="1.6" diaginertia="0.011 0.011 0.001"/>
              <geom class="visual" type="cylinder" size="0.032 0.03" zaxis="0 1 0" material="dark"/>
              <geom class="visual" fromto="0 0 0 0.015 0 -0.28" size="0.032" material="left"/>
              <geom name="left_shank_collision" class="collision" type="capsule"
                fromto="0.002 0 -0.03 0.013 0 -0.24" size="0.032"/>
              <body name="left_ankle_link" pos="0.015 0 -0.28">
                <joint name="left_ankle_pitch" class="ankle_pitch" range="-1.0 0.8"/>
                <inertial pos="0 0 0" mass="0.1" diaginertia="0.0001 0.0001 0.0001"/>
                <geom class="visual" type="cylinder" size="0.02 0.025" zaxis="0 1 0" material="dark"/>
                <body name="left_foot">
                  <joint name="left_ankle_roll" class="ankle_roll" range="-0.6 0.6"/>
                  <inertial pos="0.02 0 -0.035" mass="0.5" diaginertia="0.0003 0.0017 0.0018"/>
                  <geom class="visual" type="box" size="0.1 0.045 0.008" pos="0.03 0 -0.042"
                    material="left"/>
                  <geom name="left_sole_inner" class="sole" fromto="-0.07 -0.04 -0.038 0.13 -0.04 -0.038"/>
                  <geom name="left_sole_outer" class="sole" fromto="-0.07 0.04 -0.038 0.13 0.04 -0.038"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="right_hip_pitch_link" pos="0 -0.06 -0.04">
        <joint name="right_hip_pitch" class="pitch" range="-1.6 0.8"/>
        <inertial pos="0 0 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <geom class="visual" type="cylinder" size="0.03 0.025" zaxis="0 1 0" material="dark"/>
        <body name="right_hip_roll_link">
          <joint name="right_hip_roll" class="roll" range="-0.6 0.4"/>
          <inertial pos="0 0 -0.01" mass="0.5" diaginertia="0.0005 0.0005 0.0004"/>
          <geom class="visual" type="cylinder" size="0.03 0.025" zaxis="1 0 0" material="dark"/>
          <body name="right_thigh" pos="0 0 -0.02">
            <joint name="right_hip_yaw" class="hip_yaw" range="-0.7 0.7"/>
            <inertial pos="-0.005 0 -0.11" mass="2.5" diaginertia="0.017 0.017 0.0025"/>
            <geom class="visual" fromto="0 0 0 -0.015 0 -0.26" size="0.04" material="right"/>
            <geom name="right_thigh_collision" class="collision" type="capsule"
              fromto="0 0 -0.03 -0.012 0 -0.22" size="0.04"/>
            <body name="right_shank" pos="-0.015 0 -0.26">
              <joint name="right_knee" class="pitch" range="0 2.2"/>
              <inertial pos="0.007 0 -0.12" mass="1.6" diaginertia="0.011 0.011 0.001"/>
              <geom class="visual" type="cylinder" size="0.032 0.03" zaxis="0 1 0" material="dark"/>
              <geom class="visual" fromto="0 0 0 0.015 0 -0.28" size="0.032" material="right"/>
              <geom name="right_shank_collision" class="collision" type="capsule"
                fromto="0.002 0 -0.03 0.013 0 -0.24" size="0.032"/>
              <body name="right_ankle_link" pos="0.015 0 -0.28">
                <joint name="right_ankle_pitch" class="ankle_pitch" range="-1.0 0.8"/>
                <inertial pos="0 0 0" mass="0.1" diaginertia="0.0001 0.0001 0.0001"/>
                <geom class="visual" type="cylinder" size="0.02 0.025" zaxis="0 1 0" material="dark"/>
                <body name="right_foot">
                  <joint name="right_ankle_roll" class="ankle_roll" range="-0.6 0.6"/>
                  <inertial pos="0.02 0 -0.035" mass="0.5" diaginertia="0.0003 0.0017 0.0018"/>
                  <geom class="visual" type="box" size="0.1 0.045 0.008" pos="0.03 0 -0.042"
                    material="right"/>
                  <geom name="right_sole_inner" class="sole" fromto="-0.07 0.04 -0.038 0.13 0.04 -0.038"/>
                  <geom name="right_sole_outer" class="sole" fromto="-0.07 -0.04 -0.038 0.13 -0.04 -0.038"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="torso" pos="0 0 0.06">
        <joint name="waist_yaw" class="waist" range="-0.8 0.8"/>
        <inertial pos="-0.01 0 0.17" mass="12" diaginertia="0.16 0.13 0.07"/>
        <geom class="visual" type="box" size="0.08 0.13 0.16" pos="0 0 0.18" material="shell"/>
        <geom name="torso_collision" class="collision" type="box" size="0.08 0.13 0.16"
          pos="0 0 0.18"/>
        <body name="head" pos="0 0 0.37">
          <joint name="head_yaw" class="arm" axis="0 0 1" range="-1.2 1.2"/>
          <inertial pos="0 0 0.07" mass="2" diaginertia="0.008 0.008 0.006"/>
          <geom class="visual" type="sphere" size="0.085" pos="0 0 0.08" material="shell"/>
          <geom name="head_collision" class="collision" type="sphere" size="0.085" pos="0 0 0.08"/>
        </body>
        <body name="left_upper_arm" pos="0 0.17 0.3">
          <joint name="left_shoulder_pitch" class="arm" axis="0 1 0" range="-2.5 1.5"/>
          <inertial pos="0 0 -0.11" mass="0.9" diaginertia="0.004 0.004 0.0006"/>
          <geom class="visual" fromto="0 0 0 0 0 -0.22" size="0.035" material="shell"/>
          <body name="left_arm_roll_link">
            <joint name="left_shoulder_roll" class="arm" axis="1 0 0" range="-0.2 1.5"/>
            <inertial pos="0 0 0" mass="0.05" diaginertia="0.00002 0.00002 0.00002"/>
            <body name="left_forearm" pos="0 0 -0.23">
              <joint name="left_elbow" class="arm" axis="0 1 0" range="-2.0 0"/>
              <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.0025 0.0025 0.0004"/>
              <geom class="visual" fromto="0 0 0 0 0 -0.2" size="0.03" material="shell"/>
              <geom name="left_hand_collision" class="collision" type="sphere" size="0.035"
                pos="0 0 -0.21"/>
            </body>
          </body>
        </body>
        <body name="right_upper_arm" pos="0 -0.17 0.3">
          <joint name="right_shoulder_pitch" class="arm" axis="0 1 0" range="-2.5 1.5"/>
          <inertial pos="0 0 -0.11" mass="0.9" diaginertia="0.004 0.004 0.0006"/>
          <geom class="visual" fromto="0 0 0 0 0 -0.22" size="0.035" material="shell"/>
          <body name="right_arm_roll_link">
            <joint name="right_shoulder_roll" class="arm" axis="1 0 0" range="-1.5 0.2"/>
            <inertial pos="0 0 0" mass="0.05" diaginertia="0.00002 0.00002 0.00002"/>
            <body name="right_forearm" pos="0 0 -0.23">
              <joint name="right_elbow" class="arm" axis="0 1 0" range="-2.0 0"/>
              <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.0025 0.0025 0.0004"/>
              <geom class="visual" fromto="0 0 0 0 0 -0.2" size="0.03" material="shell"/>
              <geom name="right_hand_collision" class="collision" type="sphere" size="0.035"
                pos="0 0 -0.21"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="left_hip_pitch" joint="left_hip_pitch" class="humanoid"/>
    <position name="left_hip_roll" joint="left_hip_roll" class="humanoid"/>
    <position name="left_hip_yaw" joint="left_hip_yaw" class="hip_yaw"/>
    <position name="left_knee" joint="left_knee" class="humanoid"/>
    <position name="left_ankle_pitch" joint="left_ankle_pitch" class="ankle"/>
    <position name="left_ankle_roll" joint="left_ankle_roll" class="ankle"/>
    <position name="right_hip_pitch" joint="right_hip_pitch" class="humanoid"/>
    <position name="right_hip_roll" joint="right_hip_roll" class="humanoid"/>
    <position name="right_hip_yaw" joint="right_hip_yaw" class="hip_yaw"/>
    <position name="right_knee" joint="right_knee" class="humanoid"/>
    <position name="right_ankle_pitch" joint="right_ankle_pitch" class="ankle"/>
    <position name="right_ankle_roll" joint="right_ankle_roll" class="ankle"/>
    <position name="waist_yaw" joint="waist_yaw" class="waist"/>
    <position name="head_yaw" joint="head_yaw" class="arm"/>
    <position name="left_shoulder_pitch" joint="left_shoulder_pitch" class="arm"/>
    <position name="left_shoulder_roll" joint="left_shoulder_roll" class="arm"/>
    <position name="left_elbow" joint="left_elbow" class="arm"/>
    <position name="right_shoulder_pitch" joint="right_shoulder_pitch" class="arm"/>
    <position name="right_shoulder_roll" joint="right_shoulder_roll" class="arm"/>
    <position name="right_elbow" joint="right_elbow" class="arm"/>
  </actuator>

  <keyframe>
    <key name="home"
      qpos="0 0 0.61747670691 1 0 0 0
            -0.4 0 0 0.8 -0.4 0
            -0.4 0 0 0.8 -0.4 0
            0 0
            0.1 0.1 -0.3
            0.1 -0.1 -0.3"
      ctrl="-0.4 0 0 0.8 -0.4 0
            -0.4 0 0 0.8 -0.4 0
            0 0
            0.1 0.1 -0.3
            0.1 -0.1 -0.3"/>
  </keyframe>
</mujoco>
