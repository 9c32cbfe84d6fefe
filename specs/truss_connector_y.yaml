# NASA truss connector, Y misalignment experiments (report section 4.3.3), with the
# design that "clearly stands out": experiment 2, K_y = K_z = 1.8 N/cm, damping
# 1.26 N*s/cm. The report states no force limit; 10 N here is this example's assumption.
name: truss-connector-y-misalignment
description: >
  Connector halves 3 cm apart in Z, 3 mm offset in Y; reference moves at 2 mm/s
  to 5 mm below the fully mated position and holds 10 s.
task:
  force_limit: 10 N
  axes:
    y: {max_position_error: 3 mm, max_velocity_error: 2 mm/s}
    z: {max_position_error: 5 mm, max_velocity_error: 2 mm/s}
impedance:
  translational: {damping: 1.26 N*s/cm}
  x: {stiffness: 1.8 N/cm}
  y: {stiffness: 1.8 N/cm}
  z: {stiffness: 1.8 N/cm}
# Exported to ros2_controllers' admittance_controller running at 500 Hz: `impedtool check`
# judges the exported update at that rate.
export: {target: ros2-admittance, rate: 500 Hz}
