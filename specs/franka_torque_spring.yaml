# A torque-controlled arm (franka_ros' Cartesian impedance controller) pressing on a spring.
# The Cartesian inertia and friction along X are this example's assumptions for a Panda near
# its home pose (not measured); the controller computes torques every 1 ms (the Franka Control
# Interface's loop) and the command reaches the joints one sample later. The design is what
# franka_ros can run: K = 400 N/m (its largest translational stiffness) and its fixed damping
# 2 sqrt(K) = 40 N*s/m. The task's transient bounds (report section 2.2.1) are judged on the
# loop as it runs: a free-space step of the commanded position, a 2 N push on the tool, and a
# 5 mm step into the spring, whose transient peak must stay within the 5 N limit.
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
task:
  axes:
    x:
      force_limit: 5 N
      response:
        motion: {overshoot: 15, settling_time: 1 s}
        disturbance: {step: 2 N, settling_time: 1 s}
        contact: {step: 5 mm, settling_time: 1 s, oscillations: 8}
