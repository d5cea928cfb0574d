<!-- Isaac-Lift-Cube-Franka-v0 scene: the Panda, its table, a 5 cm cube and a goal marker.

Physics 0.01 s (the task steps twice per action, 50 Hz control), implicitfast. Contacts:
cube-table, pad-cube x2, palm-table (box-box, 4 points each), fingertip-table x2
(sphere-box, 1 point each): 18 points, 82 constraint rows. Pyramidal cone, condim 3,
impratio 1, Newton with 8 iterations / 8 line-search steps. 4 iterations converged on
the scripted grasp, but not when a policy presses the palm into the table beside the
cube: MJX's float32 solve then left the cube-table contact unconverged and launched the
cube at 10 m/s (MuJoCo C, float64, gives 0.07 m/s from the same state), which a lift
policy learned to farm for `lifting_object` (docs/probes/lift_solver_launch.md). On
16,000 states of that policy, the cube's velocity after one MJX step is within 0.62 m/s
of MuJoCo C's (100 iterations) with 8 iterations (10 or 20 change nothing), against
3.0 with 6 and 10.2 with 4. A held cube creeps down about 1.5 mm/s
(tests/test_franka.py holds it 2 s). impratio 10 cuts the creep to ~0.2 mm/s but blew
up one of six scripted grasps (at 4 iterations), so it stays 1.
-->
<mujoco model="franka_lift">
  <include file="franka_panda.xml"/>
  <option timestep="0.01" iterations="8" ls_iterations="8" cone="pyramidal" integrator="implicitfast"/>

  <worldbody>
    <body name="cube" pos="0.5 0 0.025">
      <freejoint name="cube"/>
      <geom name="cube" type="box" size="0.025 0.025 0.025" mass="0.1" rgba=".85 .2 .15 1"
            contype="2" conaffinity="1" condim="3" friction="1 0.005 0.0001"/>
    </body>
    <!-- Goal position, positioned from State.info when rendering (not simulated). -->
    <body name="target" mocap="true" pos="0.5 0 0.35">
      <geom name="target" type="sphere" size="0.02" rgba=".1 .8 .2 .5" contype="0" conaffinity="0" group="1"/>
    </body>
  </worldbody>

  <keyframe>
    <key name="home" qpos="0 -0.569 0 -2.810 0 3.037 0.741 0.04 0.04  0.5 0 0.025 1 0 0 0"
         ctrl="0 -0.569 0 -2.810 0 3.037 0.741 0.04"/>
  </keyframe>
</mujoco>
