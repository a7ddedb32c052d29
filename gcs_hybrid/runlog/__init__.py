"""The run directory: what a run writes under ``logs/`` and the figures computed from it.

Data path: a flight and ``gcs-hybrid sim`` write here; review reads it. It holds the schema of
each table log (``schema``: ``CONTROL`` for control.csv, ``STATE`` for the plant's state.csv,
written and read by name), one periodic ``writer`` (a row on disk at most ``FLUSH_S`` =
0.1 s after it is written, for the ground station and the SITL vehicle alike), the ``tlog``
writer, the writers of a run directory (config.yaml, control.csv,
events.jsonl, link.tlog, summary.json; flushed on a period while a flight runs) and the tracking
summary (``summary``: ``tracking_summary``, the keys of summary.json).
"""
