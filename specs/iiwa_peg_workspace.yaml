# A KUKA LBR iiwa 14 inserting a peg, straight down, over a row of holes in front of it: the
# design judged at every pose of the task on the arm's own model (specs/robots/iiwa14.urdf,
# published kinematic and inertial parameters), not on per-axis numbers guessed for one pose.
# The torque-based Cartesian impedance runs at 1 kHz, its command reaching the joints one
# sample later (the FRI's loop). The peg meets the hole's walls and bottom as a 20 kN/m contact
# along each translational axis. The joints' viscous friction (0.1 N*m*s/rad each) is this
# example's assumption. The configurations are three base angles (-0.6, 0, 0.6 rad) times six
# reaches, the flange held vertical (joint 6 = pi - joint 2 + joint 4); the nominal pose is
# the middle of the row at a mid reach.
name: iiwa-peg-workspace
description: Peg insertion by a 7-joint arm, judged over its workspace at 1 kHz.
impedance:
  translational: {stiffness: 1500 N/m, damping: 60 N*s/m}
controller:
  architecture: torque-based
  sample_period: 1 ms
manipulator:
  delay: 1 ms
environment:
  axes:
    translational: {stiffness: 20000 N/m}
stability:
  required_stiffness_margin: 2
  required_delay_margin: 1 ms
task:
  axes:
    translational: {force_limit: 60 N, max_position_error: 2 cm, max_velocity_error: 5 cm/s}
robot:
  model: robots/iiwa14.urdf
  end_effector: tool
  joints:
    joint1: {friction: 0.1 N*m*s/rad}
    joint2: {friction: 0.1 N*m*s/rad}
    joint3: {friction: 0.1 N*m*s/rad}
    joint4: {friction: 0.1 N*m*s/rad}
    joint5: {friction: 0.1 N*m*s/rad}
    joint6: {friction: 0.1 N*m*s/rad}
    joint7: {friction: 0.1 N*m*s/rad}
  workspace:
    nominal: 7
    configurations:
      - [-0.6, 0.2, 0, -2, 0, 0.9416, 0]
      - [-0.6, 0.5, 0, -1.55, 0, 1.0916, 0]
      - [-0.6, 0.8, 0, -1.1, 0, 1.2416, 0]
      - [-0.6, 1, 0, -0.8, 0, 1.3416, 0]
      - [-0.6, 1.1, 0, -0.55, 0, 1.4916, 0]
      - [-0.6, 1.2, 0, -0.2, 0, 1.7416, 0]
      - [0, 0.2, 0, -2, 0, 0.9416, 0]
      - [0, 0.5, 0, -1.55, 0, 1.0916, 0]
      - [0, 0.8, 0, -1.1, 0, 1.2416, 0]
      - [0, 1, 0, -0.8, 0, 1.3416, 0]
      - [0, 1.1, 0, -0.55, 0, 1.4916, 0]
      - [0, 1.2, 0, -0.2, 0, 1.7416, 0]
      - [0.6, 0.2, 0, -2, 0, 0.9416, 0]
      - [0.6, 0.5, 0, -1.55, 0, 1.0916, 0]
      - [0.6, 0.8, 0, -1.1, 0, 1.2416, 0]
      - [0.6, 1, 0, -0.8, 0, 1.3416, 0]
      - [0.6, 1.1, 0, -0.55, 0, 1.4916, 0]
      - [0.6, 1.2, 0, -0.2, 0, 1.7416, 0]
