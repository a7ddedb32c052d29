"""Printing benchmark rows (name, value, unit) as an aligned table."""

from __future__ import annotations

from collections.abc import Sequence

Row = tuple[str, float, str]


def print_table(rows: Sequence[Row], title: str | None = None) -> None:
    if title:
        print(f"== {title}")
    width = max(len(name) for name, _, _ in rows)
    for name, value, unit in rows:
        print(f"{name:<{width}}  {value:12.3f}  {unit}")
