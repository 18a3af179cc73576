"""The JSON Schema of the report (``report.schema.json``, shipped with the package).

The schema states the report's stable keys: tests validate every report the CLI writes
against it, check that its keys are exactly the fields of the report types
(:class:`~grasp_planner.report.document.Report` and the sections of
:mod:`grasp_planner.report.sections`)
and that docs/report.md documents exactly its keys. Sections allow additional keys, so
new keys are additive; renaming or removing a key listed here is a breaking change.
"""

from __future__ import annotations

import functools
import json
from importlib import resources
from typing import Any


@functools.cache
def _text() -> str:
    return resources.files("grasp_planner.report").joinpath("report.schema.json").read_text("utf-8")


def schema() -> dict[str, Any]:
    """The report schema (JSON Schema draft 2020-12) as a new dict."""
    return json.loads(_text())


def validate(report: dict[str, Any]) -> None:
    """Raise ``jsonschema.ValidationError`` unless ``report`` (a report dict) fits the schema.

    Needs jsonschema (the ``schema`` extra): without it, a
    :class:`~grasp_planner.errors.MissingExtraError` (an ``ImportError``) with the install
    command. The schema itself (:func:`schema`) needs nothing.
    """
    from grasp_planner.errors import require_modules

    require_modules("grasp_planner.report.schema.validate", "schema", ("jsonschema",))
    import jsonschema

    jsonschema.Draft202012Validator(schema()).validate(report)


def schema_keys() -> set[str]:
    """Every key the schema names, at any depth (properties of objects, $defs included)."""
    keys: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            keys.update(node.get("properties", {}))
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(schema())
    return keys


__all__ = ["schema", "schema_keys", "validate"]
