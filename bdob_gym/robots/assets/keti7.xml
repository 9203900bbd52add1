<!--
keti7: the 7-DOF roll-pitch arm of Jung et al. 2014, section 4.2 (experiment case). The paper gives its axes, segment
lengths and total mass; the rest is stated here, and this comment is its reference.

Axes from the base: roll-pitch-roll-pitch-roll-pitch-roll (roll = about the link's long axis z, pitch = about y);
the arm stands straight up at q = 0. Segment lengths from the base (mm): 36 + 78 (base, fixed, to joint 1),
then 140.0, 165.6, 114.4, 161.9, 108.1, 136.0 between joints 1..7 and 50.0 from joint 7 to the flange:
reach 0.876 m from joint 1.

Mass distribution (the paper gives only the total, 8.482 kg): the 8.482 kg are spread over the seven moving
links in proportion to length x taper, the taper falling linearly from 1.0 (link 1) to 0.5 (link 7) because
proximal links carry the larger motors. Each link is a solid cylinder whose radius falls linearly from
45 mm to 30 mm, centre of mass at mid-segment, I_transverse = m (3 r^2 + L^2) / 12, I_axial = m r^2 / 2.
Masses (kg): 1.7337 1.8798 1.1805 1.5036 0.8924 0.9824 0.3096 (sum 8.482).
Armature (reflected rotor inertia, kg m^2) 0.1 0.1 0.05 0.05 0.02 0.02 0.01: motors of about 5e-6 kg m^2
behind harmonic drives of ratio 100-160, typical of a torque-sensing arm of this size.
Torque limits (N m) 40 80 40 40 20 20 10, a plausible size for this arm: the pitch joint 2 holds about 27 N m
with the arm horizontal.
-->
<mujoco model="keti7">
  <compiler angle="radian"/>
  <actuator>
    <motor name="torq_j1" joint="joint1" ctrllimited="true" ctrlrange="-40 40"/>
    <motor name="torq_j2" joint="joint2" ctrllimited="true" ctrlrange="-80 80"/>
    <motor name="torq_j3" joint="joint3" ctrllimited="true" ctrlrange="-40 40"/>
    <motor name="torq_j4" joint="joint4" ctrllimited="true" ctrlrange="-40 40"/>
    <motor name="torq_j5" joint="joint5" ctrllimited="true" ctrlrange="-20 20"/>
    <motor name="torq_j6" joint="joint6" ctrllimited="true" ctrlrange="-20 20"/>
    <motor name="torq_j7" joint="joint7" ctrllimited="true" ctrlrange="-10 10"/>
  </actuator>
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom name="base_geom" type="cylinder" size="0.06 0.057" pos="0 0 0.057" contype="0" conaffinity="0"/>
        <body name="link1" pos="0 0 0.114">
          <joint name="joint1" armature="0.1" type="hinge" axis="0 0 1" limited="true" range="-2.967 2.967" damping="0"/>
          <inertial pos="0 0 0.0700" mass="1.7337" diaginertia="3.709396e-03 3.709396e-03 1.755371e-03"/>
          <geom name="link1_geom" type="capsule" fromto="0 0 0 0 0 0.1400" size="0.0450"/>
            <body name="link2" pos="0 0 0.1400">
              <joint name="joint2" armature="0.1" type="hinge" axis="0 1 0" limited="true" range="-2.094 2.094" damping="0"/>
              <inertial pos="0 0 0.0828" mass="1.8798" diaginertia="5.144717e-03 5.144717e-03 1.697694e-03"/>
              <geom name="link2_geom" type="capsule" fromto="0 0 0 0 0 0.1656" size="0.0425"/>
                <body name="link3" pos="0 0 0.1656">
                  <joint name="joint3" armature="0.05" type="hinge" axis="0 0 1" limited="true" range="-2.967 2.967" damping="0"/>
                  <inertial pos="0 0 0.0572" mass="1.1805" diaginertia="1.759669e-03 1.759669e-03 9.444000e-04"/>
                  <geom name="link3_geom" type="capsule" fromto="0 0 0 0 0 0.1144" size="0.0400"/>
                    <body name="link4" pos="0 0 0.1144">
                      <joint name="joint4" armature="0.05" type="hinge" axis="0 1 0" limited="true" range="-2.094 2.094" damping="0"/>
                      <inertial pos="0 0 0.0809" mass="1.5036" diaginertia="3.812924e-03 3.812924e-03 1.057219e-03"/>
                      <geom name="link4_geom" type="capsule" fromto="0 0 0 0 0 0.1619" size="0.0375"/>
                        <body name="link5" pos="0 0 0.1619">
                          <joint name="joint5" armature="0.02" type="hinge" axis="0 0 1" limited="true" range="-2.967 2.967" damping="0"/>
                          <inertial pos="0 0 0.0541" mass="0.8924" diaginertia="1.142317e-03 1.142317e-03 5.465950e-04"/>
                          <geom name="link5_geom" type="capsule" fromto="0 0 0 0 0 0.1081" size="0.0350"/>
                            <body name="link6" pos="0 0 0.1081">
                              <joint name="joint6" armature="0.02" type="hinge" axis="0 1 0" limited="true" range="-2.094 2.094" damping="0"/>
                              <inertial pos="0 0 0.0680" mass="0.9824" diaginertia="1.773621e-03 1.773621e-03 5.188300e-04"/>
                              <geom name="link6_geom" type="capsule" fromto="0 0 0 0 0 0.1360" size="0.0325"/>
                                <body name="link7" pos="0 0 0.1360">
                                  <joint name="joint7" armature="0.01" type="hinge" axis="0 0 1" limited="true" range="-2.967 2.967" damping="0"/>
                                  <inertial pos="0 0 0.0250" mass="0.3096" diaginertia="1.341600e-04 1.341600e-04 1.393200e-04"/>
                                  <geom name="link7_geom" type="capsule" fromto="0 0 0 0 0 0.0500" size="0.0300"/>
                                    <body name="flange" pos="0 0 0.0500"/>
                                </body>
                            </body>
                        </body>
                    </body>
                </body>
            </body>
        </body>
    </body>
  </worldbody>
</mujoco>
