# A torque-controlled arm (franka_ros' Cartesian impedance controller) pressing on a spring.
# The Cartesian inertia and friction along X are this example's assumptions for a Panda near
# its home pose (not measured); the controller computes torques every 1 ms (the Franka Control
# Interface's loop) and the command reaches the joints one sample later. The design is what
# franka_ros can run: K = 400 N/m (its largest translational stiffness) and its fixed damping
# 2 sqrt(K) = 40 N*s/m.
name: franka-torque-spring
description: Torque-based Cartesian impedance against a 5000 N/m spring, sampled at 1 kHz.
impedance:
  x: {stiffness: 400 N/m, damping: 40 N*s/m}
controller:
  architecture: torque-based
  sample_period: 1 ms
manipulator:
  delay: 1 ms
  axes:
    x: {inertia: 3 kg, damping: 2 N*s/m}
environment:
  axes:
    x: {stiffness: 5000 N/m}
stability:
  required_stiffness_margin: 1.5
  required_delay_margin: 2 ms
export: {target: franka}
