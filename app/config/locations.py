"""Where a problem is: file, line and key path for every error a user can cause.

Each problem becomes one line, ``file:line: scenes[1].surfaces[0].semi_axes_px: message``; the
line comes from the YAML node that the key path names.
"""

from __future__ import annotations

from typing import Any

import yaml

from quadprobe.config.yaml_input import YamlInputError, load_text
from quadprobe.errors import ConfigError
from quadprobe.stimuli.geometry import SURFACE_TYPES

# --- errors with file, key path and line ----------------------------------------------------


Loc = tuple[str | int, ...]


def format_path(loc: Loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


class Lines:
    """Line numbers of the YAML nodes, by key path."""

    def __init__(self, root: yaml.Node | None) -> None:
        self.root = root

    def resolve(self, loc: Loc) -> tuple[Loc, int | None]:
        """Return the path with pydantic's union tags dropped, and the line of its deepest node.

        A tag is a name in the error's location that is not a key of the mapping it sits in,
        while the next name is (or is a known tag with more path after it).
        """
        node = self.root
        line = node.start_mark.line + 1 if node is not None else None
        clean: list[str | int] = []
        for pos, part in enumerate(loc):
            nxt = loc[pos + 1] if pos + 1 < len(loc) else None
            if isinstance(node, yaml.MappingNode) and isinstance(part, str):
                keys = {getattr(k, "value", None): v for k, v in node.value}
                tag = nxt is not None and (
                    (part not in keys and (nxt in keys or part in _TAGS))
                    or (part in _TAGS and nxt in keys)  # a tag that is also a key ('pixel')
                )
                if tag:
                    continue  # a discriminated-union tag
                clean.append(part)
                child = keys.get(part)
                if child is None:
                    node = None
                    continue
                node = child
                line = node.start_mark.line + 1
            elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
                clean.append(part)
                if part < len(node.value):
                    node = node.value[part]
                    line = node.start_mark.line + 1
                else:
                    node = None
            elif isinstance(part, str) and part in _TAGS and nxt is not None:
                continue
            elif isinstance(part, str) and isinstance(node, yaml.SequenceNode | yaml.ScalarNode):
                continue  # a union's member (`tuple[...]`, `literal[...]`) at a list or a value
            else:
                clean.append(part)
                node = None
        return tuple(clean), line


# names pydantic puts in error locations for discriminated unions: surface types, calibration
# kinds and probe kinds
_TAGS = {*SURFACE_TYPES, "general", "sRGB", "BT.1886", "gamma", "lut", "pixel", "normal"}


def read_yaml(text: str, fname: str) -> tuple[Any, Lines]:
    """Return the parsed YAML of a text and its line map, or raise ConfigError."""
    try:
        data, node = load_text(text, fname)
    except YamlInputError as exc:
        raise ConfigError(exc.problems) from None
    if data is None:
        raise ConfigError([f"{fname}: the file is empty (or holds only comments); an experiment "
                           "file is a YAML mapping (key: value): start from `quadprobe examples "
                           "--copy DIR`"])  # fmt: skip
    if not isinstance(data, dict):
        kind = {"list": "a list", "str": "a single text", "int": "a number", "float": "a number",
                "bool": "true or false"}.get(type(data).__name__, type(data).__name__)  # fmt: skip
        raise ConfigError(
            [f"{fname}: an experiment file must be a YAML mapping (key: value), not {kind}"]
        )
    return data, Lines(node)


def describe_error(err: dict[str, Any]) -> str:
    msg = str(err["msg"])
    if err["type"] == "extra_forbidden":
        return "unknown key"
    if err["type"] == "missing":
        return "required key is missing"
    if err["type"] == "union_tag_invalid":
        ctx = err.get("ctx", {})
        key = str(ctx.get("discriminator", "type")).strip("'")
        return f"unknown {key} {ctx.get('tag')!r}; expected one of {ctx.get('expected_tags')}"
    return msg
