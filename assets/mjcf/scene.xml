<!-- The rig in a lab: floor plane, light and the "side" camera used by sstt render. -->
<mujoco model="sstt_scene">
  <include file="rig.xml"/>

  <statistic center="0 0 0.8" extent="2.0"/>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="90" elevation="-15"/>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.82 0.82 0.8" rgb2="0.72 0.72 0.7"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="key" pos="1.5 -2.5 4" dir="-0.3 0.5 -1" directional="true"/>
    <geom name="lab_floor" type="plane" size="6 6 0.05" material="grid"
          contype="0" conaffinity="0"/>
    <!-- looks along +y at the rig, world x to the right -->
    <camera name="side" pos="0.1 -2.8 0.95" xyaxes="1 0 0 0 0.1 1" fovy="45"/>
  </worldbody>
</mujoco>
