"""Write the JSON Schemas of the parameter sets and result records from their pydantic models.

`python -m regenlab_schema.json_schemas` rewrites `device.schema.json`, `pwm_drive.schema.json`
and `stride_record.schema.json`; `--check` only reports whether the checked-in files are
current (a test runs it).  The models are the one definition: the files are what other tools
read, with the models' bounds and metadata (`x-label`, `x-symbol`, `x-unit`).  The log
channels' schemas (`prosthesis_state*.schema.json`) are not generated: they are the contract
written into every log, and `log_models` mirrors them (a test keeps the two in agreement).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from .device import DeviceProfile
from .log_models import DEVICE_METADATA_NAME, SCHEMA_DIR, SCHEMA_FILES
from .pwm_drive import PwmDriveParams
from .records import AnalysisSummary, StrideRecord, TrialAnalysisRecord

DIALECT = "https://json-schema.org/draft/2020-12/schema"
Schema = dict[str, Any]


@dataclass(frozen=True)
class GeneratedSchema:
    """One schema file: its root model, further models for its `$defs`, and root keywords that
    describe the file rather than the model."""

    root: type[BaseModel]
    also: tuple[type[BaseModel], ...] = ()
    keywords: dict[str, Any] = field(default_factory=dict)


GENERATED: dict[str, GeneratedSchema] = {
    "DeviceProfile": GeneratedSchema(DeviceProfile, keywords={
        "description": "The regenlab.device metadata record's profile: drive, leg and patient parameters of one "
                       "prosthesis fit (Table 5.2 defaults).",
        "x-regenlab-metadata-name": DEVICE_METADATA_NAME}),
    "PwmDriveParams": GeneratedSchema(PwmDriveParams),
    "StrideRecord": GeneratedSchema(StrideRecord, also=(TrialAnalysisRecord, AnalysisSummary), keywords={
        "description": "One element of `strides` in `regenlab analyze --json`: one stride of a measured or simulated "
                       "trial. $defs holds its per-phase record, the whole-trial record TrialAnalysisRecord and the "
                       "summary AnalysisSummary."}),
}


def _sorted(node: Any) -> Any:
    """Keywords sorted at every level, as pydantic writes them, except that `properties` keep
    the models' field order and `default` values stay as they are."""
    if isinstance(node, list):
        return [_sorted(item) for item in node]
    if not isinstance(node, dict):
        return node
    out = {}
    for key in sorted(node):
        value = node[key]
        if key == "properties":
            out[key] = {name: _sorted(prop) for name, prop in value.items()}
        else:
            out[key] = value if key == "default" else _sorted(value)
    return out


def _rooted(node: Any, root_ref: str) -> Any:
    """References to the root model rewritten as "#"."""
    if isinstance(node, dict):
        return {key: "#" if key == "$ref" and value == root_ref else _rooted(value, root_ref)
                for key, value in node.items()}
    if isinstance(node, list):
        return [_rooted(item, root_ref) for item in node]
    return node


def schema_of(title: str) -> Schema:
    """The JSON Schema of one generated file, as a dict."""
    spec = GENERATED[title]
    models = (spec.root, *spec.also)
    _, top = models_json_schema([(model, "validation") for model in models], ref_template="#/$defs/{model}")
    definitions: Schema = dict(top["$defs"])
    root = definitions.pop(spec.root.__name__)
    document = _rooted({**root, **spec.keywords, **({"$defs": definitions} if definitions else {})},
                       f"#/$defs/{spec.root.__name__}")
    return {"$schema": DIALECT, **_sorted(document)}


def text_of(title: str) -> str:
    """The file's text: two-space indented JSON, UTF-8 characters as they are, final newline."""
    return json.dumps(schema_of(title), indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    stale = []
    for title in GENERATED:
        path = SCHEMA_DIR / SCHEMA_FILES[title]
        text = text_of(title)
        if "--check" in args:
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                stale.append(path.name)
        else:
            path.write_text(text, encoding="utf-8", newline="\n")
    if stale:
        print(f"out of date: {', '.join(stale)}; run python -m regenlab_schema.json_schemas", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
