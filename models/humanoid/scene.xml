<mujoco model="walker_humanoid scene">
  <include file="humanoid.xml"/>

  <statistic center="0 0 0.6" extent="1.2"/>

  <visual>
    <global offwidth="1280" offheight="720" azimuth="150" elevation="-15"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
  </visual>

  <asset>
    <!-- 64 x 384: the gradient renders as at 512 x 3072 (pixels differ by at most 1 of 255),
         and MuJoCo generates it in 1 ms rather than 20, most of the model's compile -->
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="64"
      height="384"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
      reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 3.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="0"
      conaffinity="0"/>
  </worldbody>

  <!-- The robot's geoms collide with nothing by default (contype 0): the soles touch the floor
    through these pairs, and the other bodies so that a fall is seen. -->
  <contact>
    <pair geom1="floor" geom2="left_sole_inner" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="floor" geom2="left_sole_outer" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="floor" geom2="right_sole_inner" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="floor" geom2="right_sole_outer" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="floor" geom2="pelvis_collision"/>
    <pair geom1="floor" geom2="torso_collision"/>
    <pair geom1="floor" geom2="head_collision"/>
    <pair geom1="floor" geom2="left_thigh_collision"/>
    <pair geom1="floor" geom2="right_thigh_collision"/>
    <pair geom1="floor" geom2="left_shank_collision"/>
    <pair geom1="floor" geom2="right_shank_collision"/>
    <pair geom1="floor" geom2="left_hand_collision"/>
    <pair geom1="floor" geom2="right_hand_collision"/>
  </contact>
</mujoco>
