"""The file is a valid spec: known keys, quantities of the right dimension, finite,
non-negative where physical (applied while loading).

Passes::

    impedance: {z: {stiffness: 0.62 N/cm}}

Fails::

    impedance: {z: {stiffness: 3 kg}}
"""

ID = "schema"
SEVERITY = "error"
check = None
