"""A suppression comment gives its reason: ``# impedtool: ignore[rule-id] reason`` (a
suppression without one is itself reported, and does not suppress).

Passes::

    impedance:
      z: {stiffness: 0.0001}  # impedtool: ignore[plausible-units] a test fixture's spring

Fails::

    impedance:
      z: {stiffness: 0.0001}  # impedtool: ignore[plausible-units]
"""

ID = "suppression-reason"
SEVERITY = "warning"
check = None
