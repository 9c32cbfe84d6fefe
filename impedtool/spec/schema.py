"""The JSON Schema of the spec format, from the pydantic models."""

from __future__ import annotations

from typing import Any

from impedtool import __version__
from impedtool.spec.models import Spec


def spec_json_schema() -> dict[str, Any]:
    schema = Spec.model_json_schema(mode="validation")
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"impedtool-spec-{__version__}",
        **schema,
    }
