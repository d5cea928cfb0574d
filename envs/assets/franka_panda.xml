<!-- Franka Emika Panda arm + hand on a table, primitives only (written for ppo-mjx).

Included by the task scenes franka_reach.xml / franka_lift.xml, which add <option>,
the target marker, the cube and the "home" keyframe. Frames and units:

* World = robot base frame (link0 at the origin, z up). The table top is the plane
  z = 0 (the Panda stands on the table, as in Isaac Lab's Franka scenes).
* Kinematics: published modified-DH (Craig) parameters. Link i's body frame is
  Rx(alpha_{i-1}) Tx(a_{i-1}) Tz(d_i), i.e. pos = (a, -d sin(alpha), d cos(alpha)),
  quat = Rx(alpha); the joint turns about the local z axis.
    i:      1      2      3      4        5       6      7     flange
    a:      0      0      0      0.0825  -0.0825  0      0.088  0
    d:      0.333  0      0.316  0        0.384   0      0      0.107
    alpha:  0     -pi/2   pi/2   pi/2    -pi/2    pi/2   pi/2   0
  The hand sits on the flange rotated -pi/4 about z. Site "tcp" is the end-effector
  frame, 0.1034 m beyond the flange along the hand z axis (the centre of the finger
  pads, Isaac Lab's ee_frame offset).
* Inertials: franka_description's published values (Gaz et al. 2019 identification),
  hand 0.73 kg, fingers 0.015 kg; armature 0.1 (reflected rotor inertia) on the arm
  joints.
* Gravity compensation (gravcomp="1" on every robot body), as the real Panda's joint
  controller does; the servos then only fight inertia, contact and payload.
* Actuators: joint position servos force-limited to the real 87 / 12 N m; joints 1-4
  kp 300 / kv 30, joints 5-7 kp 100 / kv 10; with gravity compensation these track a
  joint target to < 1 mm at the TCP within ~1 s. (Isaac Lab uses 80 / 4 without gravity
  compensation: the tasks' option actuators="isaac_lab".) The scenes use the implicitfast integrator, which makes the kv damping
  implicit; with armature 0.1 the stiffest mode (kp / armature) stays < 60 rad/s, so
  it is stable at 1/60 s. Gripper: one position servo on tendon "gripper" (mean
  finger opening, 0..0.04 m) kp 400 N/m, kv 10, fingers coupled by an equality joint
  constraint and given armature 0.05 (the gripper drive's reflected inertia).
  Closed on a 5 cm cube it squeezes with ~10 N (5 N per pad).
* Collision. Only boxes and spheres collide; arm links have no collision geoms and
  visual geoms are contype = conaffinity = 0 (group 2). contype = what a geom is,
  conaffinity = what it hits, giving exactly these pairs:
    table        contype 1  conaffinity 0
    cube         contype 2  conaffinity 1   cube-table       (box-box, 4 points)
    finger pads  contype 4  conaffinity 2   pad-cube         (box-box, 4 points each)
    palm, tips   contype 8  conaffinity 1   palm-table (box-box), fingertip-table
                                            (sphere-box, 1 point each)
  The pads (friction 1.5, condim 3, stiffer solimp) carry the grasp; the fingertip
  spheres only keep the fingers out of the table.
-->
<mujoco model="franka_panda">
  <compiler angle="radian" autolimits="true"/>

  <visual>
    <global offwidth="640" offheight="480" azimuth="130" elevation="-20"/>
    <quality shadowsize="2048"/>
  </visual>
  <statistic center="0.3 0 0.35" extent="1.0"/>

  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1=".25 .27 .3" rgb2=".18 .2 .22" width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6" reflectance=".05"/>
    <material name="white" rgba=".93 .93 .92 1" specular=".4" shininess=".5"/>
    <material name="dark" rgba=".16 .16 .18 1" specular=".3"/>
    <material name="finger" rgba=".3 .3 .32 1"/>
    <material name="table" rgba=".62 .5 .38 1" specular=".1"/>
    <material name="leg" rgba=".3 .3 .3 1"/>
  </asset>

  <default>
    <default class="panda">
      <joint type="hinge" axis="0 0 1" armature="0.1"/>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" material="white" mass="0"/>
        <default class="joint_cap">
          <geom type="cylinder" material="dark"/>
        </default>
      </default>
      <default class="pad">
        <geom type="box" contype="4" conaffinity="2" group="3" condim="3" friction="1.5 0.005 0.0001"
              solref="0.02 1" solimp="0.95 0.99 0.001" rgba=".9 .2 .2 .5" mass="0"/>
      </default>
      <default class="hand_collision">
        <geom type="box" contype="8" conaffinity="1" group="3" rgba=".2 .9 .2 .5" mass="0"/>
      </default>
      <default class="shoulder">
        <position kp="300" kv="30" forcerange="-87 87"/>
      </default>
      <default class="wrist">
        <position kp="100" kv="10" forcerange="-12 12"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.8 -1.2 2.5" dir="-0.3 0.5 -1" diffuse=".8 .8 .8" castshadow="true"/>
    <light name="fill" pos="-1 1 2" dir="0.5 -0.3 -1" diffuse=".3 .3 .3" castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="3 3 .05" material="floor" contype="0" conaffinity="0"/>

    <!-- Table: top surface at z = 0, spans x in [-0.3, 1.0], y in [-0.7, 0.7]. -->
    <geom name="table" type="box" pos="0.35 0 -0.02" size="0.65 0.7 0.02" material="table" contype="1" conaffinity="0"/>
    <geom name="leg1" type="box" pos="0.95 0.65 -0.385" size="0.025 0.025 0.345" material="leg" contype="0" conaffinity="0"/>
    <geom name="leg2" type="box" pos="0.95 -0.65 -0.385" size="0.025 0.025 0.345" material="leg" contype="0" conaffinity="0"/>
    <geom name="leg3" type="box" pos="-0.25 0.65 -0.385" size="0.025 0.025 0.345" material="leg" contype="0" conaffinity="0"/>
    <geom name="leg4" type="box" pos="-0.25 -0.65 -0.385" size="0.025 0.025 0.345" material="leg" contype="0" conaffinity="0"/>

    <body name="link0" childclass="panda">
      <inertial pos="-0.041 0 0.05" mass="0.63" diaginertia="0.00315 0.00388 0.00429"/>
      <geom class="joint_cap" size="0.09 0.006" pos="0 0 0.006"/>
      <geom class="visual" fromto="-0.07 0 0.07 0 0 0.07" size="0.065"/>
      <geom class="visual" type="cylinder" fromto="0 0 0.012 0 0 0.14" size="0.065"/>
      <geom class="joint_cap" fromto="0 0 0.14 0 0 0.16" size="0.062"/>

      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <inertial pos="0.003875 0.002081 -0.04762" mass="4.970684"
                  fullinertia="0.70337 0.70661 0.009117 -0.000139 0.006772 0.019169"/>
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom class="visual" fromto="0 0 -0.17 0 0 -0.07" size="0.062"/>
        <geom class="visual" fromto="0 -0.07 0 0 0.07 0" size="0.062"/>

        <body name="link2" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
          <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926"
                    fullinertia="0.007962 0.02811 0.025995 -0.003925 0.010254 0.000704"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom class="joint_cap" fromto="0 0 -0.075 0 0 0.075" size="0.058"/>
          <geom class="visual" fromto="0 0 0 0 -0.21 0" size="0.06"/>

          <body name="link3" pos="0 -0.316 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
            <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604"
                      fullinertia="0.037242 0.036155 0.01083 -0.004761 -0.011396 -0.012805"/>
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom class="joint_cap" fromto="0 0 -0.115 0 0 -0.095" size="0.061"/>
            <geom class="visual" fromto="0 0 -0.09 0 0 -0.02" size="0.06"/>
            <geom class="visual" fromto="0 0 -0.02 0.0825 0 0" size="0.055"/>

            <body name="link4" pos="0.0825 0 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
              <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895"
                        fullinertia="0.025853 0.019552 0.028323 0.007796 -0.001332 0.008641"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom class="joint_cap" fromto="0 0 -0.065 0 0 0.065" size="0.057"/>
              <geom class="visual" fromto="0 0 0 -0.0825 0.1 0" size="0.055"/>

              <body name="link5" pos="-0.0825 0.384 0" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
                <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946"
                          fullinertia="0.035549 0.029474 0.008627 -0.002117 -0.004037 0.000229"/>
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom class="joint_cap" fromto="0 0 -0.3 0 0 -0.28" size="0.056"/>
                <geom class="visual" fromto="0 0 -0.27 0 0 -0.1" size="0.05"/>
                <geom class="visual" fromto="0 0.03 -0.24 0 0.03 -0.08" size="0.045"/>
                <geom class="visual" fromto="0 -0.06 0 0 0.06 0" size="0.058"/>

                <body name="link6" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                  <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555"
                            fullinertia="0.001964 0.004354 0.005433 0.000109 -0.001158 0.000341"/>
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom class="joint_cap" fromto="0 0 -0.065 0 0 -0.045" size="0.058"/>
                  <geom class="visual" fromto="0 0 0 0.088 0 0" size="0.048"/>

                  <body name="link7" pos="0.088 0 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                    <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522"
                              fullinertia="0.012516 0.010027 0.004815 -0.000428 -0.001196 -0.000741"/>
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom class="visual" type="cylinder" fromto="0 0 -0.045 0 0 0.075" size="0.046"/>
                    <geom class="joint_cap" fromto="0 0 0.075 0 0 0.1" size="0.045"/>
                    <geom class="joint_cap" fromto="0.046 0 0.02 0.066 0 0.02" size="0.015"/>
                    <site name="flange" pos="0 0 0.107" size="0.005" group="4"/>

                    <body name="hand" pos="0 0 0.107" quat="0.92387953 0 0 -0.38268343" gravcomp="1">
                      <inertial pos="-0.01 0 0.03" mass="0.73" diaginertia="0.001 0.0025 0.0017"/>
                      <geom class="joint_cap" fromto="0 0 -0.007 0 0 0.006" size="0.042"/>
                      <geom class="visual" type="box" pos="0 0 0.032" size="0.028 0.095 0.026"/>
                      <geom class="joint_cap" type="box" pos="0 0 0.0555" size="0.026 0.06 0.003"/>
                      <geom name="palm" class="hand_collision" pos="0 0 0.031" size="0.03 0.1 0.027"/>
                      <site name="tcp" pos="0 0 0.1034" size="0.006" rgba="1 .5 0 1" group="4"/>

                      <body name="left_finger" pos="0 0 0.0584" gravcomp="1">
                        <inertial pos="0 0.008 0.03" mass="0.015" diaginertia="2.4e-6 2.4e-6 5e-7"/>
                        <joint name="finger_joint1" type="slide" axis="0 1 0" range="0 0.04" armature="0.05"/>
                        <geom class="visual" type="box" pos="0 0.011 0.014" size="0.011 0.011 0.014" material="finger"/>
                        <geom class="visual" type="box" pos="0 0.005 0.041" size="0.0095 0.005 0.013" material="dark"/>
                        <geom name="left_pad" class="pad" pos="0 0.005 0.045" size="0.009 0.005 0.009"/>
                        <geom name="left_tip" class="hand_collision" type="sphere" pos="0 0.005 0.048" size="0.006"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.0584" gravcomp="1">
                        <inertial pos="0 -0.008 0.03" mass="0.015" diaginertia="2.4e-6 2.4e-6 5e-7"/>
                        <joint name="finger_joint2" type="slide" axis="0 -1 0" range="0 0.04" armature="0.05"/>
                        <geom class="visual" type="box" pos="0 -0.011 0.014" size="0.011 0.011 0.014" material="finger"/>
                        <geom class="visual" type="box" pos="0 -0.005 0.041" size="0.0095 0.005 0.013" material="dark"/>
                        <geom name="right_pad" class="pad" pos="0 -0.005 0.045" size="0.009 0.005 0.009"/>
                        <geom name="right_tip" class="hand_collision" type="sphere" pos="0 -0.005 0.048" size="0.006"/>
                      </body>
                    </body>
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
    <fixed name="gripper">
      <joint joint="finger_joint1" coef="0.5"/>
      <joint joint="finger_joint2" coef="0.5"/>
    </fixed>
  </tendon>

  <equality>
    <joint name="finger_coupling" joint1="finger_joint1" joint2="finger_joint2" solref="0.02 1" solimp="0.95 0.99 0.001"/>
  </equality>

  <actuator>
    <position name="joint1" class="shoulder" joint="joint1" ctrlrange="-2.8973 2.8973"/>
    <position name="joint2" class="shoulder" joint="joint2" ctrlrange="-1.7628 1.7628"/>
    <position name="joint3" class="shoulder" joint="joint3" ctrlrange="-2.8973 2.8973"/>
    <position name="joint4" class="shoulder" joint="joint4" ctrlrange="-3.0718 -0.0698"/>
    <position name="joint5" class="wrist" joint="joint5" ctrlrange="-2.8973 2.8973"/>
    <position name="joint6" class="wrist" joint="joint6" ctrlrange="-0.0175 3.7525"/>
    <position name="joint7" class="wrist" joint="joint7" ctrlrange="-2.8973 2.8973"/>
    <position name="gripper" class="panda" tendon="gripper" kp="400" kv="10" ctrlrange="0 0.04" forcerange="-70 70"/>
  </actuator>
</mujoco>
