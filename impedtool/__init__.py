"""impedtool: end-effector impedance requirements for force-interacting manipulators.

The computation modules (:mod:`impedtool.analysis.requirements`, :mod:`impedtool.analysis.stability`)
work on plain floats and numpy arrays in SI units; :mod:`impedtool.spec` turns
YAML spec files with units into those numbers; :mod:`impedtool.report` renders
results; :mod:`impedtool.cli` is the command line.
"""

__version__ = "0.1.0"
