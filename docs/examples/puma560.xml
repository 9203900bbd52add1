<!-- A Puma-560-like arm for the "bring your own arm" walkthrough (docs/robots.md).

Kinematics after the Puma 560's standard DH parameters (a2 = 0.4318 m, d3 = 0.15005 m, a3 = 0.0203 m,
d4 = 0.4318 m, shoulder 0.67 m above the floor); link masses after Armstrong, Khatib and Burdick (ICRA
1986; link 1 assumed); inertias of uniform rods; reflected rotor inertia (armature), viscous and Coulomb
friction at the joints after Corke's Robotics Toolbox model (J_m G^2, B G^2, T_c G); torque limits
approximate. Not a calibrated model of any real Puma: a stand-in for your own arm.

The motors have no names on purpose: bdob-gym finds each joint's motor by its joint. -->
<mujoco model="puma560">
  <compiler angle="radian"/>
  <option timestep="0.0001" integrator="RK4"/>
  <default>
    <geom type="capsule" rgba="0.75 0.75 0.78 1"/>
  </default>
  <worldbody>
    <geom name="pedestal" type="cylinder" pos="0 0 0.3" size="0.09 0.3" rgba="0.3 0.3 0.35 1"/>
    <body name="link1" pos="0 0 0.67">
      <joint name="j1" axis="0 0 1" range="-2.79 2.79" armature="0.784" damping="5.8" frictionloss="24.7"/>
      <inertial pos="0 0 -0.05" mass="5.0" diaginertia="0.35 0.35 0.35"/>
      <geom fromto="0 0 -0.1 0 0 0.05" size="0.08"/>
      <body name="link2" pos="0 0.1 0">
        <joint name="j2" axis="0 1 0" range="-3.93 0.79" armature="2.325" damping="9.5" frictionloss="13.6"/>
        <inertial pos="0.2 0 0" mass="17.4" diaginertia="0.13 0.54 0.54"/>
        <geom fromto="0 0 0 0.4318 0 0" size="0.07"/>
        <body name="link3" pos="0.4318 0.05 0">
          <joint name="j3" axis="0 1 0" range="-0.79 3.93" armature="0.577" damping="3.98" frictionloss="7.1"/>
          <inertial pos="0.0203 0 0.2" mass="4.8" diaginertia="0.066 0.066 0.0125"/>
          <geom fromto="0.0203 0 0 0.0203 0 0.4318" size="0.05"/>
          <body name="link4" pos="0.0203 0 0.4318">
            <joint name="j4" axis="0 0 1" range="-1.92 2.97" armature="0.191" damping="0.41" frictionloss="0.85"/>
            <inertial pos="0 0 -0.02" mass="0.82" diaginertia="0.0018 0.0018 0.0013"/>
            <geom fromto="0 0 -0.04 0 0 0" size="0.04"/>
            <body name="link5" pos="0 0 0">
              <joint name="j5" axis="0 1 0" range="-1.75 1.75" armature="0.171" damping="0.43" frictionloss="0.67"/>
              <inertial pos="0 0 0.01" mass="0.34" diaginertia="0.0003 0.0003 0.0004"/>
              <geom type="sphere" size="0.035"/>
              <body name="link6" pos="0 0 0.0563">
                <joint name="j6" axis="0 0 1" range="-4.64 4.64" armature="0.194" damping="0.22" frictionloss="0.3"/>
                <inertial pos="0 0 0.01" mass="0.09" diaginertia="0.00015 0.00015 0.00004"/>
                <geom fromto="0 0 -0.02 0 0 0.02" size="0.025"/>
                <body name="flange" pos="0 0 0.02"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" ctrlrange="-97.6 97.6"/>
    <motor joint="j2" ctrlrange="-186.4 186.4"/>
    <motor joint="j3" ctrlrange="-89.4 89.4"/>
    <motor joint="j4" ctrlrange="-24.2 24.2"/>
    <motor joint="j5" ctrlrange="-20.1 20.1"/>
    <motor joint="j6" ctrlrange="-21.3 21.3"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 -0.5 1.0 0 0.5 0"/>
  </keyframe>
</mujoco>
