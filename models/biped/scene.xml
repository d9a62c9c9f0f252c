<mujoco model="walker_biped scene">
  <include file="biped.xml"/>

  <statistic center="0 0 0.9" extent="1.6"/>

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
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1"
      conaffinity="1"/>
  </worldbody>
</mujoco>
