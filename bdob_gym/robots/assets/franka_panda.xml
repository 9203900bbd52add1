<mujoco model="franka_panda">
  <!--
  franka_panda: the Franka Emika Panda with the dynamics identified on the real robot by
    C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic Identification of the Franka
    Emika Panda Robot With Retrieval of Feasible Parameters Using Penalty-Based Optimization",
    IEEE Robotics and Automation Letters 4(4):4147-4154, 2019,
  and the Franka Hand as a lumped load at the flange.

  Sources (numbers read from the files, not retyped):
  - Link masses, centres of mass and inertia tensors of links 1..7: GitHub marcocognetti/FrankaEmikaPandaDynModel,
    commit 24d85ce4e648e2e894c832bfeee9b16711eb1a1a, matlab/ConvertDynPars2VREP/DynPars2VREP.m (arrays m, CoM_l,
    Il), the same values as Tables VIII and IX of pdf/RA-L_2019_PandaDynIdent_SUPPLEMENTARY_MATERIAL.pdf
    (revised version of 15 October 2019). Total of links 1..7: 16.062132 kg.
  - Friction: same commit, matlab/dyn_model_panda/get_FrictionTorque.m (= Table I of the supplementary
    material): tau_f = phi1 / (1 + exp(-phi2 (q' + phi3))) - phi1 / (1 + exp(-phi2 phi3)).
  - Licence: that repository is GPL-3.0 (its LICENSE file). No code of it is used here: only the identified
    parameter values, which are published results of the cited paper (facts, cited as such).
  - Franka Hand: franka_description of GitHub frankaemika/franka_ros (Apache-2.0), robots/common/inertial.yaml
    (commit c11f000c2737acc22ed8dfeff40555b2644a4294, entry "hand": 0.73 kg, centre of mass (-0.01, 0, 0.03) m,
    inertia diag(0.001, 0.0025, 0.0017) kg m^2 in the hand frame), mounted on the flange (link8) rotated by
    -pi/4 about z (robots/common/franka_robot.xacro, commit 15d3c01cd4a9913c4ad555f525550883093b69f6); its
    collision capsule is the first self-collision capsule of robots/common/franka_hand.xacro (commit
    4e8558dd9167277ca52cd458669dec9da600fef0). The same inertial.yaml carries Gaz et al.'s link values.
  - Torque limits: franka_description robots/panda/joint_limits.yaml (commit
    b2a62ff6052db4deff8b5ad734658deea2403390): 87 N m on joints 1-4, 12 N m on joints 5-7. Joint ranges: the
    same file, equal to robosuite's.
  - Kinematics and collision meshes: robosuite 1.5.1's panda (MIT, shipped as robosuite/panda/robot.xml
    beside this file), whose body frames are Craig's modified Denavit-Hartenberg frames of the Panda, the
    frames Gaz et al. use (matlab/utils/Load_Franka_DH.m of their repository) and Franka documents; the
    collision geoms are the shipped convex hulls robosuite/panda/meshes/link*.stl.

  Frames: each link's centre of mass and its inertia about the centre of mass (axes of the link frame) are
  Gaz et al.'s, in the link frame as they give them; the comment in each body repeats their numbers, and the
  inertial holds the tensor's principal moments and axes (quat, diaginertia; reproducing the tensor to
  1e-15 kg m^2), so that MuJoCo and Pinocchio read the same numbers (MuJoCo's own diagonalization of a
  fullinertia leaves differences of about 1e-8 N m between the two engines). Checked numerically against the
  repository's own dynamic model (cpp/panda_dyn_model_example/src/GravityVector.cpp and MassMatrix.cpp,
  compiled) at 200 random poses, with the hand removed: Pinocchio's G(q) of this file agrees within
  0.21 N m (|G| up to 50 N m) and M(q) within 0.05 kg m^2 (up to 3.1). The residual difference is that code's
  own parameter vintage (its symbolic model is dated January 2019): e.g. its gravity coefficient of sin(q2) on
  joint 2 is -30.426 N m where the published tables give 9.81 x -3.1043 = -30.454 N m (Table III, column
  pi(p)); a frame mistake would show errors of the size of the terms themselves.
  Link 1: c1z is not identifiable (Table VIII marks it *) and, like I1xx and I1yy, does not enter the
  joint-space dynamics (link 1 turns about the vertical z axis only); it is 0 as in DynPars2VREP.m.
  Link 0 is fixed to the world: robosuite's inertial, no effect on the joint dynamics.

  Friction: the testbed's law is D q' + F_c tanh(q' / 0.05) (damping, frictionloss). Each joint's (D, F_c) is
  the least-squares fit of Gaz et al.'s sigmoid over |q'| <= 1 rad/s (2001 evenly spaced speeds,
  non-negative least squares; the law is odd in q', so the small asymmetry that phi3 gives the sigmoid is
  left out). RMS fit error per joint: 0.032 0.065 0.072 0.079 0.060 0.028 0.031 N m.

  Armature 0: the Panda's joint torque sensors sit on the link side of the gears, so the measured torque
  tau_J (which Gaz et al. identified against) does not contain the rotor inertia term; the link-side model
  has no reflected rotor inertia.

  Hand: on the real Panda logs of this project's franka-touch data (8 files, standing still, label-free
  rows) the RMS of tau_J - G(q) averaged over the joints is 0.32 N m with the hand and 1.54 N m without it
  (joint 2: 0.31 against 5.13 N m; joint 4: 0.52 against 3.48 N m): the logged arm carries the hand
  (scripts/franka_gravity.py).
  -->
  <compiler angle="radian" />
  <actuator>
    <motor joint="joint1" name="torq_j1" ctrllimited="true" ctrlrange="-87 87" />
    <motor joint="joint2" name="torq_j2" ctrllimited="true" ctrlrange="-87 87" />
    <motor joint="joint3" name="torq_j3" ctrllimited="true" ctrlrange="-87 87" />
    <motor joint="joint4" name="torq_j4" ctrllimited="true" ctrlrange="-87 87" />
    <motor joint="joint5" name="torq_j5" ctrllimited="true" ctrlrange="-12 12" />
    <motor joint="joint6" name="torq_j6" ctrllimited="true" ctrlrange="-12 12" />
    <motor joint="joint7" name="torq_j7" ctrllimited="true" ctrlrange="-12 12" />
  </actuator>
  <asset>
    <mesh name="link0" file="robosuite/panda/meshes/link0.stl" />
    <mesh name="link1" file="robosuite/panda/meshes/link1.stl" />
    <mesh name="link2" file="robosuite/panda/meshes/link2.stl" />
    <mesh name="link3" file="robosuite/panda/meshes/link3.stl" />
    <mesh name="link4" file="robosuite/panda/meshes/link4.stl" />
    <mesh name="link5" file="robosuite/panda/meshes/link5.stl" />
    <mesh name="link6" file="robosuite/panda/meshes/link6.stl" />
    <mesh name="link7" file="robosuite/panda/meshes/link7.stl" />
  </asset>
  <worldbody>
    <body name="link0" pos="0 0 0">
      <inertial pos="0 0 0.05" mass="4" diaginertia="0.4 0.4 0.4" />
      <geom type="mesh" mesh="link0" name="link0_collision" />
      <body name="link1" pos="0 0 0.333">
        <!-- Gaz et al. link 1: mass 4.970684 kg, centre of mass 0.003875 0.002081 0 m, inertia about it Ixx Iyy Izz Ixy Ixz Iyz = 0.70337 0.70661 0.009117 -0.000139 0.006772 0.019169 kg m^2 (as principal axes below) -->
        <inertial pos="0.003875 0.002081 0" mass="4.970684" quat="0.501217692342268 -0.49386953843305764 -0.49224657463339244 -0.512412932753168" diaginertia="0.008524556277542903 0.7034354292338563 0.7071370144886009" />
        <joint name="joint1" axis="0 0 1" limited="true" range="-2.8973 2.8973" armature="0" damping="0.2200" frictionloss="0.0934" />
        <geom type="mesh" mesh="link1" name="link1_collision" />
        <body name="link2" pos="0 0 0" quat="0.707107 -0.707107 0 0">
          <!-- Gaz et al. link 2: mass 0.646926 kg, centre of mass -0.003141 -0.02872 0.003495 m, inertia about it Ixx Iyy Izz Ixy Ixz Iyz = 0.007962 0.02811 0.025995 -0.003925 0.010254 0.000704 kg m^2 (as principal axes below) -->
          <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926" quat="0.20580509425502788 -0.95345790472119 -0.032029992774809876 0.21802836206834017" diaginertia="0.0027342504979895143 0.028300106936833852 0.031032642565176634" />
          <joint name="joint2" axis="0 0 1" limited="true" range="-1.7628 1.7628" armature="0" damping="0.2317" frictionloss="0.2644" />
          <geom type="mesh" mesh="link2" name="link2_collision" />
          <body name="link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0">
            <!-- Gaz et al. link 3: mass 3.228604 kg, centre of mass 0.027518 0.039252 -0.066502 m, inertia about it Ixx Iyy Izz Ixy Ixz Iyz = 0.037242 0.036155 0.01083 -0.004761 -0.011396 -0.012805 kg m^2 (as principal axes below) -->
            <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604" quat="0.5033748604449838 0.2904198188988718 0.49378178099673287 -0.6468768286300212" diaginertia="0.0012463544407238128 0.04147925727066559 0.04150138828861058" />
            <joint name="joint3" axis="0 0 1" limited="true" range="-2.8973 2.8973" armature="0" damping="0.1565" frictionloss="0.2054" />
            <geom type="mesh" mesh="link3" name="link3_collision" />
            <body name="link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0">
              <!-- Gaz et al. link 4: mass 3.587895 kg, centre of mass -0.05317 0.104419 0.027454 m, inertia about it Ixx Iyy Izz Ixy Ixz Iyz = 0.025853 0.019552 0.028323 0.007796 -0.001332 0.008641 kg m^2 (as principal axes below) -->
              <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895" quat="0.0040275810074821665 0.528055825166226 0.753308644323255 -0.39200371233842174" diaginertia="0.010620083333833179 0.028148276242039767 0.034959640424127046" />
              <joint name="joint4" axis="0 0 1" limited="true" range="-3.0718 -0.0698" armature="0" damping="0.4939" frictionloss="0.2447" />
              <geom type="mesh" mesh="link4" name="link4_collision" />
              <body name="link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0">
                <!-- Gaz et al. link 5: mass 1.225946 kg, centre of mass -0.011953 0.041065 -0.038437 m, inertia about it Ixx Iyy Izz Ixy Ixz Iyz = 0.035549 0.029474 0.008627 -0.002117 -0.004037 0.000229 kg m^2 (as principal axes below) -->
                <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946" quat="0.10835180238847329 0.7489900792142138 -0.09110497342440432 0.6472817253524107" diaginertia="0.00803437047260799 0.02885309126066156 0.03676253826673043" />
                <joint name="joint5" axis="0 0 1" limited="true" range="-2.8973 2.8973" armature="0" damping="0.2412" frictionloss="0.2391" />
                <geom type="mesh" mesh="link5" name="link5_collision" />
                <body name="link6" pos="0 0 0" quat="0.707107 0.707107 0 0">
                  <!-- Gaz et al. link 6: mass 1.666555 kg, centre of mass 0.060149 -0.014117 -0.010517 m, inertia about it Ixx Iyy Izz Ixy Ixz Iyz = 0.001964 0.004354 0.005433 0.000109 -0.001158 0.000341 kg m^2 (as principal axes below) -->
                  <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555" quat="0.9838676776503132 -0.09178110174688647 -0.14478662523995417 -0.05116107298261096" diaginertia="0.0015978650692349983 0.004310373704197246 0.005842761226567757" />
                  <joint name="joint6" axis="0 0 1" limited="true" range="-0.0175 3.7525" armature="0" damping="0.0352" frictionloss="0.1265" />
                  <geom type="mesh" mesh="link6" name="link6_collision" />
                  <body name="link7" pos="0.088 0 0" quat="0.707107 0.707107 0 0">
                    <!-- Gaz et al. link 7: mass 0.735522 kg, centre of mass 0.010517 -0.004252 0.061597 m, inertia about it Ixx Iyy Izz Ixy Ixz Iyz = 0.012516 0.010027 0.004815 -0.000428 -0.001196 -0.000741 kg m^2 (as principal axes below) -->
                    <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522" quat="0.09186079019795595 0.7539865750842356 0.015908110650689762 0.6502405492065816" diaginertia="0.00451802998091931 0.010105477144356218 0.012734492874724472" />
                    <joint name="joint7" axis="0 0 1" limited="true" range="-2.8973 2.8973" armature="0" damping="0.1288" frictionloss="0.1882" />
                    <geom type="mesh" mesh="link7" name="link7_collision" />
                    <body name="flange" pos="0 0 0.107">
                      <body name="hand" quat="0.9238795 0 0 -0.3826834">
                        <inertial pos="-0.01 0 0.03" mass="0.73" diaginertia="0.001 0.0025 0.0017" />
                        <geom type="capsule" fromto="0 -0.05 0.04 0 0.05 0.04" size="0.04" name="hand_collision" />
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
</mujoco>
