"""The compiled step loop of the insertion simulation.

Everything else is in pyproject.toml. Cython compiles ``impedtool/analysis/insertion_kernel.py``,
the same file that runs as Python where no compiled module is installed (its pure-Python mode),
so there is one source text. Where no C compiler is found the build still succeeds, without the
extension; `impedtool --version` and every `simulate` then say that the step loop runs as
Python (about 500 times slower, the same results). ``IMPEDTOOL_REQUIRE_COMPILED=1`` makes that
a build error instead.
"""

import os
import sys

from Cython.Build import cythonize
from setuptools import Extension, setup

# Contraction into fused multiply-adds would change the last bits against the Python
# reference the compiled loop is tested to; MSVC does not contract under its default /fp:precise.
FLAGS = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
REQUIRED = os.environ.get("IMPEDTOOL_REQUIRE_COMPILED", "") not in ("", "0")

setup(ext_modules=cythonize(
    [Extension("impedtool.analysis.insertion_kernel",
               ["impedtool/analysis/insertion_kernel.py"], extra_compile_args=FLAGS,
               optional=not REQUIRED)],
    compiler_directives={"language_level": 3}, quiet=True))
