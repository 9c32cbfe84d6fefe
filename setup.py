"""The optional C step loop of the insertion simulation (impedtool/_insertion_c.c).

Everything else is in pyproject.toml. The extension is optional: where it does not build (no
C compiler), impedtool runs the same step loop from Python, compiled by numba if installed.
"""

import sys

from setuptools import Extension, setup

# Contraction into fused multiply-adds would change the last bits against the Python
# reference the C port is tested to; MSVC does not contract under its default /fp:precise.
FLAGS = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]

setup(ext_modules=[Extension("impedtool._insertion_c", ["src/impedtool/_insertion_c.c"],
                             extra_compile_args=FLAGS, optional=True)])
