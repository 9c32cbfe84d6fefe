name: unstable-against-spring
impedance:
  x: {stiffness: 500 N/m, damping: 50 N*s/m}
manipulator:
  delay: 0.09 s
  axes:
    x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
environment:
  axes:
    x: {stiffness: 50 lbf/in}
