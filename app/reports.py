"""What the analyses share to write a report: matplotlib without a display, and a Markdown
table of a data frame's rows (pure helpers: no quadprobe module below them)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from quadprobe.markdown import cell_text, markdown_table


def pyplot() -> Any:
    """Return matplotlib's pyplot on the Agg backend (files only: no display is needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def frame_table(df: Any, cols: Sequence[str]) -> list[str]:
    """Return the Markdown lines of a data frame's rows in these columns (the first left)."""
    return markdown_table(list(cols), [[cell_text(r[c]) for c in cols] for _, r in df.iterrows()],
                          left_columns=1)  # fmt: skip
