"""Markdown tables for the reports (preview, analysis, benchmark)."""

from __future__ import annotations

import math
from collections.abc import Sequence


def markdown_table(
    head: Sequence[str], rows: Sequence[Sequence[object]], *, left_columns: int = 1
) -> list[str]:
    """Return a Markdown table's lines, then a blank line (which ends a table).

    The first `left_columns` columns are aligned left (names), the rest right (numbers).
    """
    rule = ["---" if i < left_columns else "---:" for i in range(len(head))]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(rule) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return [*lines, ""]


def cell_text(x: object) -> str:
    """Return a table cell's text: a float to 3 significant digits ("-" for NaN)."""
    if isinstance(x, float):
        return "-" if math.isnan(x) else f"{x:.3g}"
    return str(x)


def file_safe(name: str) -> str:
    """Return a name fit for a file name: letters, digits, '-', '_' and '.' kept, '_' else."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)
