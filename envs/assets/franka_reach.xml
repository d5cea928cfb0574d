<!-- Isaac-Reach-Franka-v0 scene: the Panda on its table and a pose target marker.

Physics 1/60 s (the task steps twice per action, 30 Hz control), implicitfast (servo
damping implicit). Contacts: palm and fingertips against the table only (6 points,
34 constraint rows with the 9 joint limits and the finger coupling). Newton with
2 iterations / 4 line-search steps: without a grasp the solve converges in one or two
Newton steps (the tests check < 5 mm / 0.02 rad servo tracking of IK poses).
-->
<mujoco model="franka_reach">
  <include file="franka_panda.xml"/>
  <option timestep="0.0166666667" iterations="2" ls_iterations="4" cone="pyramidal" integrator="implicitfast"/>

  <worldbody>
    <!-- Pose target, positioned from State.info when rendering (not simulated). -->
    <body name="target" mocap="true" pos="0.5 0 0.3">
      <geom name="target" type="sphere" size="0.012" rgba=".1 .8 .2 .6" contype="0" conaffinity="0" group="1"/>
      <geom name="target_x" type="capsule" fromto="0 0 0 0.06 0 0" size="0.004" rgba=".9 .1 .1 .8" contype="0" conaffinity="0" group="1"/>
      <geom name="target_y" type="capsule" fromto="0 0 0 0 0.06 0" size="0.004" rgba=".1 .9 .1 .8" contype="0" conaffinity="0" group="1"/>
      <geom name="target_z" type="capsule" fromto="0 0 0 0 0 0.06" size="0.004" rgba=".1 .1 .9 .8" contype="0" conaffinity="0" group="1"/>
    </body>
  </worldbody>

  <keyframe>
    <key name="home" qpos="0 -0.569 0 -2.810 0 3.037 0.741 0.04 0.04"
         ctrl="0 -0.569 0 -2.810 0 3.037 0.741 0.04"/>
  </keyframe>
</mujoco>
