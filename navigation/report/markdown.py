"""Markdown for the reports: one table writer and the formats of numbers the reports share.

table(["measure", "value"], [("trials", "3"), ("delivered", pct(2 / 3))], align="lr")
# | measure | value |
# |---|---:|
# | trials | 3 |
# | delivered | 66.7 % |
"""

from collections.abc import Iterable, Sequence

from navigation.errors import UsageError

__all__ = ["cell", "num", "pct", "table"]

_RULES = {"l": "---", "r": "---:", "c": ":---:"}


def cell(value: object) -> str:
    """``value`` as the text of a table cell: ``|`` escaped, line breaks made spaces."""
    return str(value).replace("|", "\\|").replace("\n", " ")


def table(header: Sequence[str], rows: Iterable[Sequence[object]], align: str = "") -> str:
    """A markdown table: the header, the rule and one line per row, without a final newline.

    Every cell goes through :func:`cell`, so write ``|`` as it is.

    Args:
        header: the column titles.
        rows: the cells of each row, as many as the header has; anything ``str`` takes.
        align: one letter per column, ``l`` (left), ``r`` (right) or ``c`` (centre);
            empty: every column left.

    Returns:
        The table's lines joined by newlines.

    Raises:
        UsageError: an ``align`` of another length than the header, or another letter, or a
            row of another length than the header.
    """
    align = align or "l" * len(header)
    if len(align) != len(header) or set(align) - set(_RULES):
        raise UsageError(
            f"align = {align!r} for {len(header)} columns: give one of l, r, c per column"
        )
    lines = [_line(header), "|" + "|".join(_RULES[a] for a in align) + "|"]
    for row in rows:
        if len(row) != len(header):
            raise UsageError(f"row {list(row)!r}: give {len(header)} cells, one per column")
        lines.append(_line(row))
    return "\n".join(lines)


def pct(fraction: float | None, decimals: int = 1) -> str:
    """A fraction as a percentage (``0.5`` -> ``"50.0 %"``); ``"-"`` for None."""
    return "-" if fraction is None else f"{100 * fraction:.{decimals}f} %"


def num(value: float | None, fmt: str, unit: str = "") -> str:
    """A number in the format ``fmt`` (``".2f"``) followed by ``unit``; ``"-"`` for None."""
    return "-" if value is None else f"{value:{fmt}}{unit}"


def _line(cells: Sequence[object]) -> str:
    return "| " + " | ".join(cell(c) for c in cells) + " |"
