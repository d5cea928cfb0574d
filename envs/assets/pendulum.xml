<!-- Swing-up pendulum: a hinge with a light rod and a point-like bob.
     The bob mass is set per episode by envs.pendulum.Pendulum (body_mass of "bob"). -->
<mujoco model="pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.01" integrator="Euler">
    <flag contact="disable" constraint="disable"/>
  </option>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".2 .3 .4" rgb2=".1 .15 .2" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance=".1"/>
  </asset>
  <worldbody>
    <light pos="0 -1 2" dir="0 1 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.8" size="2 2 .05" material="grid" contype="0" conaffinity="0"/>
    <geom name="mount" type="cylinder" fromto="0 -0.05 0 0 0.05 0" size="0.03" rgba=".5 .5 .5 1" contype="0" conaffinity="0"/>
    <camera name="front" pos="0 -2.2 0" xyaxes="1 0 0 0 0 1"/>
    <site name="top" pos="0 0 0.5" size="0.02" rgba="0 1 0 .6"/>
    <body name="bob" pos="0 0 0">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.005"/>
      <!-- Point-like bob 0.5 m below the hinge; rod is massless. -->
      <inertial pos="0 0 -0.5" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.01" rgba=".8 .8 .8 1" contype="0" conaffinity="0"/>
      <geom name="bob" type="sphere" pos="0 0 -0.5" size="0.05" rgba=".9 .3 .2 1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <!-- Torque limit: ctrl in [-1, 1] times gear = +-1.0 N m. -->
    <motor name="torque" joint="hinge" gear="1.0" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
