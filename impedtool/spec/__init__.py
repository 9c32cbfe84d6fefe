"""Spec files: YAML with units, validated by pydantic, converted to SI at this boundary.

:mod:`impedtool.spec.resolve` turns a loaded spec into the records the analyses take.
"""

from impedtool.spec.loader import LoadedSpec, load_spec, load_specs, parse_spec

__all__ = ["LoadedSpec", "load_spec", "load_specs", "parse_spec"]
