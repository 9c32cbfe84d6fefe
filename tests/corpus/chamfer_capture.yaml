name: misalignment-beyond-the-chamfer
# A 40 deg chamfer to 3.25 cm is 27.3 mm wide: a 32.5 mm misalignment lands on the flat face.
task:
  insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 40 deg, friction: 0.3,
              lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm, slot_end_depth: 5 cm,
              reference_final_depth: 8 cm}
impedance:
  y: {stiffness: 0.62 N/cm}
  z: {stiffness: 0.035 N/cm}
