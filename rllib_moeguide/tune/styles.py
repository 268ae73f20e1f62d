"""How a report tells its rows apart: each row's name (method and setting), and in figures one (colour, line style)
per row, the same in every figure."""

from __future__ import annotations

__all__ = ["ROW_LINESTYLES", "row_name", "row_style"]

#: Line styles past matplotlib's 10 cycle colours (C0-C9), so that an 11th row is not drawn as the 1st ("--" is left
#: for dashed reference levels).
ROW_LINESTYLES = ("-", "-.", ":")


def row_style(i: int) -> tuple[str, str]:
    """The ``i``-th row's (colour, line style): distinct for the first 30 rows."""
    return f"C{i % 10}", ROW_LINESTYLES[(i // 10) % len(ROW_LINESTYLES)]


def row_name(method: str, setting: str) -> str:
    """A row's name in tables and legends: ``method (setting)``, or the method alone."""
    return f"{method} ({setting})" if setting else method
