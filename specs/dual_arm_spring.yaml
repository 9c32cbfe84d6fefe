# Two testbed arms joined by an 18.4 lbf/in spring, both with the same impedance, as in the
# report's dual-arm experiment (section 5.1.2, figures 5-7 and 5-8). Identical arms and delays:
# the coupled loop is exactly the single arm against twice the spring.
name: dual-arm-spring-stability
description: Coordinated dual-arm stability through a connecting spring.
impedance:
  x: {stiffness: 40 N/cm, damping: 10 N*s/cm}
manipulator:
  delay: 0.09 s
  axes:
    x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
environment:
  axes:
    x: {stiffness: 18.4 lbf/in}
dual_arm:
  coupling: {stiffness: 18.4 lbf/in, damping: 0 N*s/m}
stability:
  required_stiffness_margin: 1.2
