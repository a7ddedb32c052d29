"""Benchmarks: each module exposes ``run() -> list[tuple[name, value, unit]]``."""
