name: wrong-dimension
impedance:
  z: {stiffness: 3 kg}
