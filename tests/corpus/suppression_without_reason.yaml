name: suppression-without-reason
task:
  force_limit: 10 N
  axes:
    z: {max_position_error: 1 cm}
impedance:
  z: {stiffness: 20 N/cm}  # impedtool: ignore[force-limit]
