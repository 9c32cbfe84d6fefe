name: measured-impedance-differs
impedance:
  x: {stiffness: 6 lbf/in, damping: 3 lbf*s/in}
verification:
  parameter_tolerance_percent: 10
  measurements: [../../specs/measurements/testbed_x_force.csv]
