"""Spec files: YAML with units, validated by pydantic, converted to SI at this boundary."""

from impedtool.spec.loader import LoadedSpec, load_spec, parse_spec

__all__ = ["LoadedSpec", "load_spec", "parse_spec"]
