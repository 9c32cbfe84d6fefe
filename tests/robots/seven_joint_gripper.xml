<!-- A seven-joint arm with a two-finger gripper, written for impedtool's tests in the form the
     robot-model ecosystem publishes arms (MuJoCo Menagerie's layout): position actuators as
     <general> with gain and affine bias on every arm joint, a gripper whose two slide joints
     are tied by an equality and driven through a tendon, a keyframe listing every joint, and
     visual and collision meshes whose files are not shipped (every body's inertia is given
     explicitly). The kinematics are the Franka Panda's published ones (its modified DH frames
     and joint ranges); the inertias are this file's own round values. -->
<mujoco model="seven_joint_gripper">
  <compiler angle="radian" meshdir="assets" autolimits="true"/>
  <option integrator="implicit"/>
  <default>
    <default class="arm">
      <joint armature="0.1" damping="1" axis="0 0 1" range="-2.9 2.9"/>
      <general dyntype="none" biastype="affine" ctrlrange="-2.9 2.9" forcerange="-87 87"/>
      <default class="wrist">
        <general forcerange="-12 12"/>
      </default>
      <default class="finger">
        <joint axis="0 1 0" type="slide" range="0 0.04"/>
      </default>
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom type="mesh" group="3"/>
      </default>
    </default>
  </default>
  <asset>
    <mesh name="base_v" file="base_visual.obj"/>
    <mesh name="upper_v" file="upper_visual.obj"/>
    <mesh name="upper_c" file="upper_collision.stl"/>
    <mesh name="fore_v" file="fore_visual.obj"/>
    <mesh name="wrist_c" file="wrist_collision.stl"/>
    <mesh name="hand_v" file="hand_visual.obj"/>
    <mesh name="finger_v" file="finger_visual.obj"/>
  </asset>
  <worldbody>
    <body name="base" childclass="arm">
      <inertial mass="0.6" pos="-0.04 0 0.05" diaginertia="0.003 0.004 0.004"/>
      <geom mesh="base_v" class="visual"/>
      <body name="link1" pos="0 0 0.333">
        <inertial mass="4" pos="0 0 -0.05" diaginertia="0.7 0.7 0.01"/>
        <joint name="joint1"/>
        <geom mesh="upper_v" class="visual"/>
        <geom mesh="upper_c" class="collision"/>
        <body name="link2" quat="1 -1 0 0">
          <inertial mass="0.6" pos="0 -0.03 0" diaginertia="0.008 0.028 0.026"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
            <inertial mass="3.2" pos="0.03 0.04 -0.07" diaginertia="0.037 0.036 0.011"/>
            <joint name="joint3"/>
            <geom mesh="fore_v" class="visual"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
              <inertial mass="3.6" pos="-0.05 0.1 0.03" diaginertia="0.026 0.02 0.028"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <inertial mass="1.2" pos="-0.01 0.04 -0.04" diaginertia="0.036 0.03 0.009"/>
                <joint name="joint5"/>
                <geom mesh="wrist_c" class="collision"/>
                <body name="link6" quat="1 1 0 0">
                  <inertial mass="1.7" pos="0.06 -0.01 -0.01" diaginertia="0.002 0.004 0.005"/>
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                    <inertial mass="0.7" pos="0.01 0 0.06" diaginertia="0.013 0.01 0.005"/>
                    <joint name="joint7"/>
                    <body name="hand" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834">
                      <inertial mass="0.73" pos="-0.01 0 0.03" diaginertia="0.001 0.0025 0.0017"/>
                      <geom mesh="hand_v" class="visual"/>
                      <body name="left_finger" pos="0 0 0.0584">
                        <inertial mass="0.015" pos="0 0 0" diaginertia="2.4e-6 2.4e-6 7.5e-7"/>
                        <joint name="finger_left" class="finger"/>
                        <geom mesh="finger_v" class="visual"/>
                        <geom type="box" size="0.0085 0.004 0.0085" pos="0 0.0055 0.0445"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.0584" quat="0 0 0 1">
                        <inertial mass="0.015" pos="0 0 0" diaginertia="2.4e-6 2.4e-6 7.5e-7"/>
                        <joint name="finger_right" class="finger"/>
                        <geom mesh="finger_v" class="visual"/>
                        <geom type="box" size="0.0085 0.004 0.0085" pos="0 0.0055 0.0445"/>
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
    <fixed name="grip">
      <joint joint="finger_left" coef="0.5"/>
      <joint joint="finger_right" coef="0.5"/>
    </fixed>
  </tendon>
  <equality>
    <joint joint1="finger_left" joint2="finger_right" solimp="0.95 0.99 0.001" solref="0.005 1"/>
  </equality>
  <actuator>
    <general class="arm" name="servo1" joint="joint1" gainprm="4500" biasprm="0 -4500 -450"/>
    <general class="arm" name="servo2" joint="joint2" gainprm="4500" biasprm="0 -4500 -450"/>
    <general class="arm" name="servo3" joint="joint3" gainprm="3500" biasprm="0 -3500 -350"/>
    <general class="arm" name="servo4" joint="joint4" gainprm="3500" biasprm="0 -3500 -350"/>
    <general class="wrist" name="servo5" joint="joint5" gainprm="2000" biasprm="0 -2000 -200"/>
    <general class="wrist" name="servo6" joint="joint6" gainprm="2000" biasprm="0 -2000 -200"/>
    <general class="wrist" name="servo7" joint="joint7" gainprm="2000" biasprm="0 -2000 -200"/>
    <general class="arm" name="gripper" tendon="grip" forcerange="-100 100" ctrlrange="0 255"
             gainprm="0.0157 0 0" biasprm="0 -100 -10"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0 -1.57079 0 1.57079 -0.7853 0.04 0.04"/>
  </keyframe>
</mujoco>
