# One testbed arm pushing on the spring fixture of report section 5.1.1 (figures 5-4 to 5-6):
# position dynamics of about 4.5 Hz, 0.09 s computational delay in the force path, and the
# impedance of the chapter-6 identification test (3 lbf/in, 3 lbf*s/in along X). The testbed's
# Cartesian controller is digital, 30 ms (report section 3): the loop is judged sampled, with
# the 0.09 s delay as 3 samples.
name: testbed-spring-stability
description: Single arm against a 50 lbf/in spring, delay 0.09 s.
impedance:
  x: {stiffness: 3 lbf/in, damping: 3 lbf*s/in}
manipulator:
  delay: 0.09 s
  axes:
    x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
controller:
  sample_period: 30 ms
  filter: backward-euler
environment:
  axes:
    x: {stiffness: 50 lbf/in}
stability:
  required_stiffness_margin: 1.5
  required_delay_margin: 0.02 s
  damping: [1 lbf*s/in, 2 lbf*s/in, 3 lbf*s/in, 5 lbf*s/in, 10 lbf*s/in]
verification:
  excitation: force
  magnitude_tolerance_db: 3
  parameter_tolerance_percent: 10
  measurements: [measurements/testbed_x_force.csv]
