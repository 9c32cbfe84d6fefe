name: unit-left-out
impedance:
  z: {stiffness: 0.0001, damping: 150}
