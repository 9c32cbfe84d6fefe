name: thin-margins
impedance:
  x: {stiffness: 100 N/m, damping: 1000 N*s/m}
manipulator:
  delay: 0.09 s
  axes:
    x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
environment:
  axes:
    x: {stiffness: 50 lbf/in}
stability:
  required_delay_margin: 1 s
