<mujoco model="butterfly_robot scene">
  <include file="butterfly_robot.xml"/>

  <statistic center="0 0 0" extent="0.3"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global offwidth="1280" offheight="960"/>
    <!-- A 512 shadow map draws the picture of the default 4096 (0.06 % of the pixels differ
         by more than 8 levels) in half the time; see butterfly_mj/mujoco/render.py. -->
    <quality shadowsize="512"/>
  </visual>

  <worldbody>
    <light name="key" pos="0.3 0.4 1.0" dir="-0.3 -0.4 -1" directional="true"/>
    <!-- The vision camera looks along -z at the hinge: image x = world x, image y = world y. -->
    <camera name="vision" pos="0 0 0.75" xyaxes="1 0 0 0 1 0" fovy="35"/>
    <camera name="oblique" pos="0.35 0.1 0.6" xyaxes="0.87 0 -0.5 0 1 0" fovy="40"/>
  </worldbody>
</mujoco>
