"""Markdown building blocks for the texture report: a table and a titled section.

Both return lists of lines, so a report is a list of lines joined once at the end, and a table
is written the same way wherever it appears (``| a | b |`` rows under a ``|---|---:|`` rule).
Cells are turned into text with ``str``; format numbers before passing them in.
"""

from collections.abc import Iterable, Sequence

from texture.errors import ParameterError

__all__ = ["section", "table"]

_RULES = {"l": "---", "r": "---:"}


def table(header: Sequence[str], rows: Iterable[Sequence[object]], align: str) -> list[str]:
    """A markdown table: the header, the alignment rule, then one line per row.

    Args:
        header: the column titles.
        rows: the cells of each row, one per column.
        align: one letter per column, ``l`` (left) or ``r`` (right), e.g. ``"rlr"``.

    Returns:
        The lines of the table, without line ends.

    Raises:
        ParameterError: ``align`` or a row does not have one entry per column, or ``align``
            holds a letter other than ``l`` and ``r``.
    """
    if len(align) != len(header) or set(align) - set(_RULES):
        raise ParameterError(
            f"align {align!r} must give l or r for each of the {len(header)} columns"
        )
    lines = [_row(header), "|" + "|".join(_RULES[a] for a in align) + "|"]
    for cells in rows:
        if len(cells) != len(header):
            raise ParameterError(
                f"row {list(cells)!r} has {len(cells)} cells; the table has {len(header)} columns"
            )
        lines.append(_row(cells))
    return lines


def _row(cells: Iterable[object]) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def section(title: str, *blocks: Sequence[str]) -> list[str]:
    """A level-2 heading and its blocks (paragraphs, tables), each after a blank line.

    Args:
        title: the heading text, without ``##``.
        blocks: each a list of lines, such as one paragraph or a :func:`table`.

    Returns:
        The lines, starting with the blank line that separates the section from what precedes it.
    """
    lines = ["", f"## {title}"]
    for block in blocks:
        lines += ["", *block]
    return lines
