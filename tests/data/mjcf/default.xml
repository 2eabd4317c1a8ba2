<mujoco model="sagabot">
  <compiler angle="radian" autolimits="true" />
  <option timestep="0.01" integrator="Euler" solver="Newton" iterations="100" tolerance="1e-08" cone="pyramidal" gravity="0 0 -9.81" />
  <default>
    <geom solimp="0.9 0.95 0.001 0.5 2" />
  </default>
  <visual>
    <headlight ambient=".45 .45 .45" diffuse=".55 .55 .55" specular="0 0 0" />
    <quality shadowsize="0" />
    <global offwidth="640" offheight="640" />
    <map znear="0.001" />
  </visual>
  <asset>
    <material name="white" rgba="1 1 1 1" emission="1" specular="0" shininess="0" reflectance="0" />
    <material name="black" rgba="0 0 0 1" emission="0" specular="0" shininess="0" reflectance="0" />
    <material name="body" rgba=".85 .25 .15 1" specular="0" />
    <material name="part" rgba=".2 .3 .8 1" specular="0" />
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="0.22 0.22 0.0001" material="white" group="0" contype="0" conaffinity="1" />
    <camera name="top" pos="0 0 1.2" projection="orthographic" fovy="0.43" />
    <body name="arena">
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1" />
      <geom name="wall0" type="box" size="0.005 0.0183726193 0.2" pos="0.205 0 -0.05" euler="0 0 0" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall1" type="box" size="0.005 0.0183726193 0.2" pos="0.201885589 0.0355978764 -0.05" euler="0 0 0.174532925" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall2" type="box" size="0.005 0.0183726193 0.2" pos="0.192636987 0.0701141294 -0.05" euler="0 0 0.34906585" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall3" type="box" size="0.005 0.0183726193 0.2" pos="0.177535208 0.1025 -0.05" euler="0 0 0.523598776" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall4" type="box" size="0.005 0.0183726193 0.2" pos="0.157039111 0.13177146 -0.05" euler="0 0 0.698131701" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall5" type="box" size="0.005 0.0183726193 0.2" pos="0.13177146 0.157039111 -0.05" euler="0 0 0.872664626" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall6" type="box" size="0.005 0.0183726193 0.2" pos="0.1025 0.177535208 -0.05" euler="0 0 1.04719755" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall7" type="box" size="0.005 0.0183726193 0.2" pos="0.0701141294 0.192636987 -0.05" euler="0 0 1.22173048" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall8" type="box" size="0.005 0.0183726193 0.2" pos="0.0355978764 0.201885589 -0.05" euler="0 0 1.3962634" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall9" type="box" size="0.005 0.0183726193 0.2" pos="1.25526297e-17 0.205 -0.05" euler="0 0 1.57079633" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall10" type="box" size="0.005 0.0183726193 0.2" pos="-0.0355978764 0.201885589 -0.05" euler="0 0 1.74532925" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall11" type="box" size="0.005 0.0183726193 0.2" pos="-0.0701141294 0.192636987 -0.05" euler="0 0 1.91986218" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall12" type="box" size="0.005 0.0183726193 0.2" pos="-0.1025 0.177535208 -0.05" euler="0 0 2.0943951" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall13" type="box" size="0.005 0.0183726193 0.2" pos="-0.13177146 0.157039111 -0.05" euler="0 0 2.26892803" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall14" type="box" size="0.005 0.0183726193 0.2" pos="-0.157039111 0.13177146 -0.05" euler="0 0 2.44346095" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall15" type="box" size="0.005 0.0183726193 0.2" pos="-0.177535208 0.1025 -0.05" euler="0 0 2.61799388" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall16" type="box" size="0.005 0.0183726193 0.2" pos="-0.192636987 0.0701141294 -0.05" euler="0 0 2.7925268" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall17" type="box" size="0.005 0.0183726193 0.2" pos="-0.201885589 0.0355978764 -0.05" euler="0 0 2.96705973" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall18" type="box" size="0.005 0.0183726193 0.2" pos="-0.205 2.51052594e-17 -0.05" euler="0 0 3.14159265" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall19" type="box" size="0.005 0.0183726193 0.2" pos="-0.201885589 -0.0355978764 -0.05" euler="0 0 3.31612558" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall20" type="box" size="0.005 0.0183726193 0.2" pos="-0.192636987 -0.0701141294 -0.05" euler="0 0 3.4906585" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall21" type="box" size="0.005 0.0183726193 0.2" pos="-0.177535208 -0.1025 -0.05" euler="0 0 3.66519143" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall22" type="box" size="0.005 0.0183726193 0.2" pos="-0.157039111 -0.13177146 -0.05" euler="0 0 3.83972435" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall23" type="box" size="0.005 0.0183726193 0.2" pos="-0.13177146 -0.157039111 -0.05" euler="0 0 4.01425728" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall24" type="box" size="0.005 0.0183726193 0.2" pos="-0.1025 -0.177535208 -0.05" euler="0 0 4.1887902" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall25" type="box" size="0.005 0.0183726193 0.2" pos="-0.0701141294 -0.192636987 -0.05" euler="0 0 4.36332313" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall26" type="box" size="0.005 0.0183726193 0.2" pos="-0.0355978764 -0.201885589 -0.05" euler="0 0 4.53785606" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall27" type="box" size="0.005 0.0183726193 0.2" pos="-3.76578891e-17 -0.205 -0.05" euler="0 0 4.71238898" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall28" type="box" size="0.005 0.0183726193 0.2" pos="0.0355978764 -0.201885589 -0.05" euler="0 0 4.88692191" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall29" type="box" size="0.005 0.0183726193 0.2" pos="0.0701141294 -0.192636987 -0.05" euler="0 0 5.06145483" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall30" type="box" size="0.005 0.0183726193 0.2" pos="0.1025 -0.177535208 -0.05" euler="0 0 5.23598776" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall31" type="box" size="0.005 0.0183726193 0.2" pos="0.13177146 -0.157039111 -0.05" euler="0 0 5.41052068" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall32" type="box" size="0.005 0.0183726193 0.2" pos="0.157039111 -0.13177146 -0.05" euler="0 0 5.58505361" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall33" type="box" size="0.005 0.0183726193 0.2" pos="0.177535208 -0.1025 -0.05" euler="0 0 5.75958653" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall34" type="box" size="0.005 0.0183726193 0.2" pos="0.192636987 -0.0701141294 -0.05" euler="0 0 5.93411946" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall35" type="box" size="0.005 0.0183726193 0.2" pos="0.201885589 -0.0355978764 -0.05" euler="0 0 6.10865238" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="ceiling" type="cylinder" size="0.21 0.0025" pos="0 0 0.1525" material="white" group="3" contype="0" conaffinity="0" />
    </body>
    <body name="robot" pos="0 0 0">
      <freejoint name="root" />
      <inertial pos="0 0 0.024" mass="0.2" diaginertia="4.66666667e-05 4.66666667e-05 4e-05" />
      <geom name="chassis" type="cylinder" size="0.02 0.02" pos="0 0 0.024" material="body" group="1" contype="2" conaffinity="0" mass="0" condim="3" friction="0.2" />
      <geom name="nose" type="box" size="0.006 0.0025 0.0005" pos="0.013 0 0.0445" rgba="1 .9 .2 1" group="2" contype="0" conaffinity="0" mass="0" />
      <geom name="castor_front" type="sphere" size="0.004" pos="0.014 0 0.004" material="part" group="2" contype="1" conaffinity="0" condim="1" priority="1" mass="0" />
      <geom name="castor_back" type="sphere" size="0.004" pos="-0.014 0 0.004" material="part" group="2" contype="1" conaffinity="0" condim="1" priority="1" mass="0" />
      <site name="fb_touch" type="box" size="0.0075 0.025 0.02" pos="0.0175 0 0.024" group="4" />
      <site name="bb_touch" type="box" size="0.0075 0.025 0.02" pos="-0.0175 0 0.024" group="4" />
      <camera name="eye_left" pos="0.02 0 0.03" />
      <camera name="eye_right" pos="0.02 0 0.03" />
      <body name="wheel_left" pos="0 0.015 0.008">
        <joint name="wheel_left" type="hinge" axis="0 1 0" armature="3e-05" damping="0" />
        <geom name="wheel_left" type="cylinder" size="0.008 0.0015" zaxis="0 1 0" material="part" group="2" contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001" mass="0.01" />
      </body>
      <body name="wheel_right" pos="0 -0.015 0.008">
        <joint name="wheel_right" type="hinge" axis="0 1 0" armature="3e-05" damping="0" />
        <geom name="wheel_right" type="cylinder" size="0.008 0.0015" zaxis="0 1 0" material="part" group="2" contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001" mass="0.01" />
      </body>
      <body name="frw" pos="0.0141421356 -0.0141421356 0.02" euler="0 0 -0.785398163">
        <joint name="frw" type="hinge" axis="0 0 1" stiffness="0.0002" damping="1e-05" range="-1.2 1.2" armature="1e-07" />
        <geom name="frw" type="capsule" fromto="0 0 0 0.015 0 0" size="0.0008" material="part" group="2" contype="2" conaffinity="0" condim="1" priority="1" mass="0.001" />
        <site name="frw_touch" type="capsule" fromto="0 0 0 0.015 0 0" size="0.0024" group="4" />
      </body>
      <body name="brw" pos="-0.0141421356 -0.0141421356 0.02" euler="0 0 -2.35619449">
        <joint name="brw" type="hinge" axis="0 0 1" stiffness="0.0002" damping="1e-05" range="-1.2 1.2" armature="1e-07" />
        <geom name="brw" type="capsule" fromto="0 0 0 0.015 0 0" size="0.0008" material="part" group="2" contype="2" conaffinity="0" condim="1" priority="1" mass="0.001" />
        <site name="brw_touch" type="capsule" fromto="0 0 0 0.015 0 0" size="0.0024" group="4" />
      </body>
      <body name="blw" pos="-0.0141421356 0.0141421356 0.02" euler="0 0 2.35619449">
        <joint name="blw" type="hinge" axis="0 0 1" stiffness="0.0002" damping="1e-05" range="-1.2 1.2" armature="1e-07" />
        <geom name="blw" type="capsule" fromto="0 0 0 0.015 0 0" size="0.0008" material="part" group="2" contype="2" conaffinity="0" condim="1" priority="1" mass="0.001" />
        <site name="blw_touch" type="capsule" fromto="0 0 0 0.015 0 0" size="0.0024" group="4" />
      </body>
      <body name="flw" pos="0.0141421356 0.0141421356 0.02" euler="0 0 0.785398163">
        <joint name="flw" type="hinge" axis="0 0 1" stiffness="0.0002" damping="1e-05" range="-1.2 1.2" armature="1e-07" />
        <geom name="flw" type="capsule" fromto="0 0 0 0.015 0 0" size="0.0008" material="part" group="2" contype="2" conaffinity="0" condim="1" priority="1" mass="0.001" />
        <site name="flw_touch" type="capsule" fromto="0 0 0 0.015 0 0" size="0.0024" group="4" />
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="left" joint="wheel_left" kv="0.003" forcerange="-0.003 0.003" ctrlrange="-11.25 11.25" />
    <velocity name="right" joint="wheel_right" kv="0.003" forcerange="-0.003 0.003" ctrlrange="-11.25 11.25" />
  </actuator>
  <sensor>
    <touch name="FB" site="fb_touch" />
    <touch name="BB" site="bb_touch" />
    <touch name="FRW" site="frw_touch" />
    <touch name="BRW" site="brw_touch" />
    <touch name="BLW" site="blw_touch" />
    <touch name="FLW" site="flw_touch" />
  </sensor>
</mujoco>
