name: force-limit-exceeded
task:
  force_limit: 10 N
  axes:
    z: {max_position_error: 1 cm, max_velocity_error: 1 cm/s}
impedance:
  z: {stiffness: 20 N/cm, damping: 1 N*s/cm}
