"""A suppression comment gives its reason: ``# impedtool: ignore[rule-id] reason`` (a
suppression without one is itself reported, and does not suppress).

Passes::

    friction: 0.3  # impedtool: ignore[chamfer-jam] the report's experiment 4 jammed

Fails::

    friction: 0.3  # impedtool: ignore[chamfer-jam]
"""

ID = "suppression-reason"
SEVERITY = "warning"
check = None
