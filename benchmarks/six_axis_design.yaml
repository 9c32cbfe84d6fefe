# The design benchmark's spec: a six-axis connector insertion with every kind of range the
# design command takes (friction, chamfer angle, misalignment, environment stiffness), each
# axis with a force or torque limit and a position loop against the environment.
name: six-axis-connector-with-ranges
task:
  force_limit: 40 N
  torque_limit: 4 N*m
  axes:
    x: {max_position_error: 1 cm, max_velocity_error: 0.5 cm/s}
    y: {max_velocity_error: 0.5 cm/s}
    z: {max_velocity_error: 0.5 cm/s}
    rotational: {max_position_error: 2 deg, max_velocity_error: 1 deg/s}
  insertion:
    insertion_axis: z
    lateral_axis: y
    chamfer_angle: 43..47 deg
    friction: 0.2..0.5
    lateral_misalignment: 1..1.25 cm
    chamfer_end_depth: 1 cm
    slot_end_depth: 3 cm
    reference_final_depth: 5 cm
impedance:
  translational: {damping: 200 N*s/m}
  rotational: {damping: 5 N*m*s/rad}
manipulator:
  delay: 0.03 s
  axes:
    translational: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
    rotational: {inertia: 0.5 kg*m^2, damping: 30 N*m*s/rad, stiffness: 400 N*m/rad}
environment:
  axes:
    translational: {stiffness: 5000..20000 N/m}
    rotational: {stiffness: 50..200 N*m/rad}
stability:
  required_stiffness_margin: 1.2
  required_delay_margin: 0.01 s
