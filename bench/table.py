"""Benchmark rows (name, value, unit[, target]) printed as one aligned table.

A target is a string ``"<= 50"`` or ``">= 100"`` in the row's unit; the table then says whether
the figure meets it (``yes`` / ``NO``)."""

from __future__ import annotations

from collections.abc import Sequence

Row = tuple[str, float, str] | tuple[str, float, str, str]


def meets(value: float, target: str) -> bool:
    """Whether ``value`` meets ``target`` (``"<= x"`` or ``">= x"``)."""
    op, bound = target.split()
    return value <= float(bound) if op == "<=" else value >= float(bound)


def print_table(rows: Sequence[Row], title: str | None = None) -> None:
    """Print the rows: figure, measured value, unit, target and whether it is met."""
    if title:
        print(f"== {title}")
    width = max(len(row[0]) for row in rows)
    print(f"{'figure':<{width}}  {'measured':>12}  {'unit':<12}  {'target':<10}  met")
    for row in rows:
        name, value, unit = row[:3]
        target = row[3] if len(row) > 3 else ""
        met = ("yes" if meets(value, target) else "NO") if target else ""
        print(f"{name:<{width}}  {value:12.3f}  {unit:<12}  {target:<10}  {met}")
