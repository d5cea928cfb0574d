<!-- Planar biped walker (walker2d-like) with a head; see envs/biped.py.

     Root: slide x, slide z, hinge y on the torso. qpos[1] is the absolute height of
     the torso centre (the z slide has ref = the torso's body z, so qpos0 stands the
     default biped on the floor). All hinges turn about -y: positive is counter-
     clockwise in the side view (x to the right): torso leaning back, thigh or shin
     swinging forward, toes up; so knees bend in [-150, 0] deg.

     Leg length is scaled per episode by envs.biped.Biped._apply_params, which rewrites
     body_pos of shin/foot, geom_pos/geom_size of the thigh/shin capsules and
     body_ipos/body_inertia of thigh/shin; the XML values are the scale-1 leg.

     Contacts: only floor <-> body geoms (floor contype=1 conaffinity=0, colliders
     contype=0 conaffinity=1), so there is no self-collision. Every geom collides with
     the floor: 2 per capsule (torso, thighs, shins, feet) + 1 (head sphere) = 15
     contact points. (With only feet, torso and head colliding, a policy learned to
     slide at 11 m/s in the splits with its thighs and shins under the floor.)

     Cameras: "track" is a side view that follows the centre of mass; the free camera
     (camera -1, set by <statistic> and <visual>) frames the biped standing at x = 0. -->
<mujoco model="biped">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.005" iterations="4" ls_iterations="4" solver="Newton">
    <flag eulerdamp="disable"/>
  </option>
  <statistic center="0 0 0.75" extent="2"/>
  <visual>
    <global offwidth="640" offheight="480" azimuth="90" elevation="-15"/>
  </visual>
  <default>
    <joint type="hinge" axis="0 -1 0" limited="true" armature="0.01" damping="0.1"/>
    <!-- Contacts stiffer than the default (timeconst 0.02 s): 2 x timestep. -->
    <geom contype="0" conaffinity="0" condim="3" friction="1.0 0.005 0.0001" solref="0.01 1" rgba=".8 .6 .4 1"/>
    <motor ctrlrange="-1 1" ctrllimited="true"/>
    <default class="collider">
      <geom conaffinity="1"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".2 .3 .4" rgb2=".1 .15 .2" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance=".1"/>
  </asset>
  <worldbody>
    <light pos="0 -2 4" dir="0 0.5 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="0"/>
    <body name="torso" pos="0 0 1.21">
      <camera name="track" mode="trackcom" pos="0 -3 0.2" xyaxes="1 0 0 0 0.25 1"/>
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" ref="1.21" limited="false" armature="0" damping="0"/>
      <joint name="rooty" type="hinge" limited="false" armature="0" damping="0"/>
      <!-- torso_mass (torso + head) = 10 kg by default. -->
      <geom name="torso" class="collider" type="capsule" size="0.07 0.2" mass="8"/>
      <geom name="head" class="collider" type="sphere" pos="0 0 0.32" size="0.1" mass="2" rgba=".9 .7 .5 1"/>
      <body name="thigh_r" pos="0 -0.08 -0.2">
        <joint name="hip_r" range="-50 100"/>
        <geom name="thigh_r" class="collider" type="capsule" pos="0 0 -0.225" size="0.05 0.225" mass="4"/>
        <body name="shin_r" pos="0 0 -0.45">
          <joint name="knee_r" range="-150 0"/>
          <geom name="shin_r" class="collider" type="capsule" pos="0 0 -0.25" size="0.04 0.25" mass="3"/>
          <body name="foot_r" pos="0 0 -0.5">
            <joint name="ankle_r" range="-45 45"/>
            <geom name="foot_r" class="collider" type="capsule" fromto="-0.05 0 0 0.15 0 0" size="0.06" mass="2"/>
          </body>
        </body>
      </body>
      <body name="thigh_l" pos="0 0.08 -0.2">
        <joint name="hip_l" range="-50 100"/>
        <geom name="thigh_l" class="collider" type="capsule" pos="0 0 -0.225" size="0.05 0.225" mass="4" rgba=".6 .45 .3 1"/>
        <body name="shin_l" pos="0 0 -0.45">
          <joint name="knee_l" range="-150 0"/>
          <geom name="shin_l" class="collider" type="capsule" pos="0 0 -0.25" size="0.04 0.25" mass="3" rgba=".6 .45 .3 1"/>
          <body name="foot_l" pos="0 0 -0.5">
            <joint name="ankle_l" range="-45 45"/>
            <geom name="foot_l" class="collider" type="capsule" fromto="-0.05 0 0 0.15 0 0" size="0.06" mass="2" rgba=".6 .45 .3 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- ctrl in [-1, 1] times gear: +-100 N m at hips and knees, +-60 N m at ankles. -->
    <motor name="hip_r" joint="hip_r" gear="100"/>
    <motor name="knee_r" joint="knee_r" gear="100"/>
    <motor name="ankle_r" joint="ankle_r" gear="60"/>
    <motor name="hip_l" joint="hip_l" gear="100"/>
    <motor name="knee_l" joint="knee_l" gear="100"/>
    <motor name="ankle_l" joint="ankle_l" gear="60"/>
  </actuator>
</mujoco>
