name: suppressed-with-reason
task:
  force_limit: 10 N
  axes:
    z: {max_position_error: 1 cm}
impedance:
  # impedtool: ignore[force-limit] the fixture limits travel to 5 mm in practice
  z: {stiffness: 20 N/cm}
