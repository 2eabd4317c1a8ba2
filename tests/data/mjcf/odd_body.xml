<mujoco model="sagabot">
  <compiler angle="radian" autolimits="true" />
  <option timestep="0.01" integrator="Euler" solver="Newton" iterations="100" tolerance="1e-08" cone="pyramidal" gravity="0 0 -12.753" />
  <default>
    <geom solimp="0.9 0.95 0.0013 0.5 2" />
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
    <geom name="floor" type="plane" size="0.286 0.286 0.00013" material="white" group="0" contype="0" conaffinity="1" />
    <camera name="top" pos="0 0 0.9165" projection="orthographic" fovy="0.559" />
    <body name="arena">
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1" />
      <geom name="wall0" type="box" size="0.0065 0.0510325444 0.15275" pos="0.2665 0 0.04225" euler="0 0 0" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall1" type="box" size="0.0065 0.0510325444 0.15275" pos="0.248503849 0.096270904 0.04225" euler="0 0 0.369599136" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall2" type="box" size="0.0065 0.0510325444 0.15275" pos="0.196945876 0.179539889 0.04225" euler="0 0 0.739198271" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall3" type="box" size="0.0065 0.0510325444 0.15275" pos="0.118789272 0.238561017 0.04225" euler="0 0 1.10879741" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall4" type="box" size="0.0065 0.0510325444 0.15275" pos="0.0245895178 0.265363158 0.04225" euler="0 0 1.47839654" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall5" type="box" size="0.0065 0.0510325444 0.15275" pos="-0.0729311869 0.256326534 0.04225" euler="0 0 1.84799568" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall6" type="box" size="0.0065 0.0510325444 0.15275" pos="-0.160602131 0.212671591 0.04225" euler="0 0 2.21759481" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall7" type="box" size="0.0065 0.0510325444 0.15275" pos="-0.226582867 0.140294171 0.04225" euler="0 0 2.58719395" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall8" type="box" size="0.0065 0.0510325444 0.15275" pos="-0.261962331 0.0489692465 0.04225" euler="0 0 2.95679309" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall9" type="box" size="0.0065 0.0510325444 0.15275" pos="-0.261962331 -0.0489692465 0.04225" euler="0 0 3.32639222" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall10" type="box" size="0.0065 0.0510325444 0.15275" pos="-0.226582867 -0.140294171 0.04225" euler="0 0 3.69599136" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall11" type="box" size="0.0065 0.0510325444 0.15275" pos="-0.160602131 -0.212671591 0.04225" euler="0 0 4.06559049" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall12" type="box" size="0.0065 0.0510325444 0.15275" pos="-0.0729311869 -0.256326534 0.04225" euler="0 0 4.43518963" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall13" type="box" size="0.0065 0.0510325444 0.15275" pos="0.0245895178 -0.265363158 0.04225" euler="0 0 4.80478876" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall14" type="box" size="0.0065 0.0510325444 0.15275" pos="0.118789272 -0.238561017 0.04225" euler="0 0 5.1743879" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall15" type="box" size="0.0065 0.0510325444 0.15275" pos="0.196945876 -0.179539889 0.04225" euler="0 0 5.54398704" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="wall16" type="box" size="0.0065 0.0510325444 0.15275" pos="0.248503849 -0.096270904 0.04225" euler="0 0 5.91358617" material="black" group="0" contype="0" conaffinity="2" friction="0.2" />
      <geom name="ceiling" type="cylinder" size="0.273 0.00325" pos="0 0 0.19825" material="white" group="3" contype="0" conaffinity="0" />
    </body>
    <body name="robot" pos="0 0 0">
      <freejoint name="root" />
      <inertial pos="0 0 0.0312" mass="0.27" diaginertia="0.00010647 0.00010647 9.126e-05" />
      <geom name="chassis" type="cylinder" size="0.026 0.026" pos="0 0 0.0312" material="body" group="1" contype="2" conaffinity="0" mass="0" condim="3" friction="0.2" />
      <geom name="nose" type="box" size="0.0078 0.00325 0.00065" pos="0.0169 0 0.05785" rgba="1 .9 .2 1" group="2" contype="0" conaffinity="0" mass="0" />
      <geom name="castor_front" type="sphere" size="0.0052" pos="0.0182 0 0.0052" material="part" group="2" contype="1" conaffinity="0" condim="1" priority="1" mass="0" />
      <geom name="castor_back" type="sphere" size="0.0052" pos="-0.0182 0 0.0052" material="part" group="2" contype="1" conaffinity="0" condim="1" priority="1" mass="0" />
      <site name="fb_touch" type="box" size="0.00705761184 0.0325 0.026" pos="0.0254423882 0 0.0312" group="4" />
      <site name="bb_touch" type="box" size="0.00705761184 0.0325 0.026" pos="-0.0254423882 0 0.0312" group="4" />
      <camera name="eye_left" pos="0.026 0 0.039" />
      <camera name="eye_right" pos="0.026 0 0.039" />
      <body name="wheel_left" pos="0 0.02145 0.0091">
        <joint name="wheel_left" type="hinge" axis="0 1 0" armature="5.07e-05" damping="0" />
        <geom name="wheel_left" type="sphere" size="0.0091" zaxis="0 1 0" material="part" group="2" contype="1" conaffinity="0" condim="4" friction="0.85 0.0016575 0.00013" mass="0.01" />
      </body>
      <body name="wheel_right" pos="0 -0.02145 0.0091">
        <joint name="wheel_right" type="hinge" axis="0 1 0" armature="5.07e-05" damping="0" />
        <geom name="wheel_right" type="sphere" size="0.0091" zaxis="0 1 0" material="part" group="2" contype="1" conaffinity="0" condim="4" friction="0.85 0.0016575 0.00013" mass="0.01" />
      </body>
      <body name="frw" pos="0.0183847763 -0.0183847763 0.026" euler="0 0 -0.785398163">
        <joint name="frw" type="hinge" axis="0 0 1" stiffness="0.000507" damping="2.535e-05" range="-1.2 1.2" armature="1.69e-07" />
        <geom name="frw" type="capsule" fromto="0 0 0 0.0221 0 0" size="0.00104" material="part" group="2" contype="2" conaffinity="0" condim="1" priority="1" mass="0.001" />
        <site name="frw_touch" type="capsule" fromto="0 0 0 0.0221 0 0" size="0.00312" group="4" />
      </body>
      <body name="brw" pos="-0.0183847763 -0.0183847763 0.026" euler="0 0 -2.35619449">
        <joint name="brw" type="hinge" axis="0 0 1" stiffness="0.000507" damping="2.535e-05" range="-1.2 1.2" armature="1.69e-07" />
        <geom name="brw" type="capsule" fromto="0 0 0 0.0221 0 0" size="0.00104" material="part" group="2" contype="2" conaffinity="0" condim="1" priority="1" mass="0.001" />
        <site name="brw_touch" type="capsule" fromto="0 0 0 0.0221 0 0" size="0.00312" group="4" />
      </body>
      <body name="blw" pos="-0.0183847763 0.0183847763 0.026" euler="0 0 2.35619449">
        <joint name="blw" type="hinge" axis="0 0 1" stiffness="0.000507" damping="2.535e-05" range="-1.2 1.2" armature="1.69e-07" />
        <geom name="blw" type="capsule" fromto="0 0 0 0.0221 0 0" size="0.00104" material="part" group="2" contype="2" conaffinity="0" condim="1" priority="1" mass="0.001" />
        <site name="blw_touch" type="capsule" fromto="0 0 0 0.0221 0 0" size="0.00312" group="4" />
      </body>
      <body name="flw" pos="0.0183847763 0.0183847763 0.026" euler="0 0 0.785398163">
        <joint name="flw" type="hinge" axis="0 0 1" stiffness="0.000507" damping="2.535e-05" range="-1.2 1.2" armature="1.69e-07" />
        <geom name="flw" type="capsule" fromto="0 0 0 0.0221 0 0" size="0.00104" material="part" group="2" contype="2" conaffinity="0" condim="1" priority="1" mass="0.001" />
        <site name="flw_touch" type="capsule" fromto="0 0 0 0.0221 0 0" size="0.00312" group="4" />
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="left" joint="wheel_left" kv="0.00507" forcerange="-0.00507 0.00507" ctrlrange="-10.4285714 10.4285714" />
    <velocity name="right" joint="wheel_right" kv="0.00507" forcerange="-0.00507 0.00507" ctrlrange="-10.4285714 10.4285714" />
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
