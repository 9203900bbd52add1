<!--
planar2: the 2-DOF arm of Jung et al. 2014, section 4.1 (simulation case), in a vertical plane under gravity.

The paper does not give the arm's parameters; bdob-gym chooses plausible ones for a light two-link arm:
  link 1: length 0.50 m, mass 4.0 kg, solid cylinder of radius 0.04 m, centre of mass at mid-length
  link 2: length 0.40 m, mass 2.5 kg, solid cylinder of radius 0.035 m, centre of mass at mid-length
Inertia about the centre of mass: I_axial = m r^2 / 2, I_transverse = m (3 r^2 + L^2) / 12.
  link 1: I_t = 4.0 (3 * 0.04^2 + 0.5^2) / 12 = 0.0849333, I_a = 0.0032
  link 2: I_t = 2.5 (3 * 0.035^2 + 0.4^2) / 12 = 0.0340990, I_a = 0.00153125
Both joints turn about the world -y axis, so that q = 0 points the arm along +x (horizontal) and a positive
angle lifts it. The flange body sits at the tip of link 2 (where the paper's 5 kg payload goes).
-->
<mujoco model="planar2">
  <compiler angle="radian"/>
  <actuator>
    <motor name="torq_j1" joint="joint1" ctrllimited="true" ctrlrange="-200 200"/>
    <motor name="torq_j2" joint="joint2" ctrllimited="true" ctrlrange="-100 100"/>
  </actuator>
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom name="base_geom" type="cylinder" size="0.06 0.05" pos="0 0 -0.05" contype="0" conaffinity="0"/>
      <body name="link1" pos="0 0 0">
        <joint name="joint1" type="hinge" axis="0 -1 0" limited="true" range="-3.1 3.1" damping="0"/>
        <inertial pos="0.25 0 0" mass="4.0" diaginertia="0.0032 0.0849333333333 0.0849333333333"/>
        <geom name="link1_geom" type="capsule" fromto="0 0 0 0.5 0 0" size="0.04"/>
        <body name="link2" pos="0.5 0 0">
          <joint name="joint2" type="hinge" axis="0 -1 0" limited="true" range="-3.1 3.1" damping="0"/>
          <inertial pos="0.2 0 0" mass="2.5" diaginertia="0.00153125 0.0340989583333 0.0340989583333"/>
          <geom name="link2_geom" type="capsule" fromto="0 0 0 0.4 0 0" size="0.035"/>
          <body name="flange" pos="0.4 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
