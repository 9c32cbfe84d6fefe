# NASA truss connector, X misalignment experiments (report section 4.3.2), with the
# best design found there: experiment 5, K_x = 1.08 N/cm, K_z = 0.36 N/cm
# (K_x/K_z = 0.33), translational damping 1.26 N*s/cm, very stiff rotations.
# The report states no force limit; 10 N here is this example's assumption.
name: truss-connector-x-misalignment
description: >
  Connector halves 3.8 cm apart in Z, 1 cm offset in X; reference moves at 0.2 cm/s
  to 0.5 cm below the fully engaged position and holds 10 s.
task:
  force_limit: 10 N
  torque_limit: 5 N*m
  axes:
    x: {max_position_error: 1 cm, max_velocity_error: 0.2 cm/s}
    z: {max_position_error: 0.5 cm, max_velocity_error: 0.2 cm/s}
impedance:
  translational: {damping: 1.26 N*s/cm}
  x: {stiffness: 1.08 N/cm}
  y: {stiffness: 1.08 N/cm}
  z: {stiffness: 0.36 N/cm}
  rotational: {stiffness: 500 N*m/rad, damping: 50 N*m*s/rad}
