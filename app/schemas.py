"""Writes data_schema/*.schema.json from the models: ``python -m quadprobe.schemas [DIR]``."""

from __future__ import annotations

import json
import sys
from importlib import resources
from pathlib import Path
from typing import Any

from quadprobe.config.models import ExperimentModel
from quadprobe.session.records import MONOCULAR, STEREO, Layout
from quadprobe.tasks import LAYOUTS

#: The schemas as installed (package data `quadprobe.data_schema`: data_schema/ of the source).
SCHEMA_DIR = Path(str(resources.files("quadprobe.data_schema")))


def experiment_schema() -> dict[str, Any]:
    """Return the JSON Schema of the experiment file, generated from `ExperimentModel`."""
    schema = ExperimentModel.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return schema


def trial_schema() -> dict[str, Any]:
    """Return the JSON Schema of one row of a gauge session's CSV (`MONOCULAR` layout)."""
    schema = _ordered(MONOCULAR)
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["description"] = (
        "One row of a quadprobe session CSV, columns in the order of 'properties'. "
        + (schema.get("description") or "")
    ).strip()
    return schema


def _ordered(layout: Layout) -> dict[str, Any]:
    """The record type's schema, its properties in column order, its `required` list in the
    layout's `schema_order`."""
    schema = layout.record.model_json_schema()
    props = schema["properties"]
    schema["properties"] = {c: props[c] for c in layout.columns}
    required = set(schema["required"])
    schema["required"] = [c for c in layout.schema_order if c in required]
    return schema


def layout_schema(layout: Layout) -> dict[str, Any]:
    """Return the JSON Schema of one row of a session CSV in another layout (stereo, motion),
    its properties in column order."""
    schema = _ordered(layout)
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["description"] = (
        f"One row of a quadprobe session CSV in the {layout.name} layout, columns in the order "
        "of 'properties'. " + (schema.get("description") or "")
    ).strip()
    return schema


def stereo_trial_schema() -> dict[str, Any]:
    """Return the JSON Schema of one row of a stereo session's CSV (`STEREO` layout)."""
    return layout_schema(STEREO)


def schema_file(layout: Layout) -> str:
    """Return the name of a layout's schema in data_schema/."""
    return "trial.schema.json" if layout is MONOCULAR else f"trial-{layout.name}.schema.json"


def render(schema: dict[str, Any]) -> str:
    """Return the schema as the exact text stored in data_schema/."""
    # keys keep the models' order: a trial row's properties are its columns, in order
    return json.dumps(schema, indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the schemas into DIR (default: data_schema/ of the source tree)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else SCHEMA_DIR
    out.mkdir(parents=True, exist_ok=True)
    (out / "experiment.schema.json").write_text(render(experiment_schema()), encoding="utf-8")
    (out / "trial.schema.json").write_text(render(trial_schema()), encoding="utf-8")
    for layout in LAYOUTS[1:]:
        (out / schema_file(layout)).write_text(render(layout_schema(layout)), encoding="utf-8")
    names = ", ".join(schema_file(lay) for lay in LAYOUTS)
    print(f"wrote experiment.schema.json, {names} into {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
