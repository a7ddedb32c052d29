"""Log review: read a run directory (or a tlog), compute its metrics, plot it, report it.

Data path: after the run, off line; it reads what runlog wrote (or any ground station's tlog).

``run_reader`` reads control.csv, events.jsonl, summary.json, config.yaml and link.tlog (``tlog``)
tolerantly; ``signals`` picks each plotted quantity from the best source a run holds; ``metrics``
are pure functions over arrays; ``plots`` draws the PNGs; ``report`` formats the terminal table,
the JSON and the HTML file; ``command`` is ``gcs-hybrid review``. ``sweep`` reviews a sweep
directory (gcs_hybrid.study): its summary, failure cases and the figures of ``sweep_plots``.
"""
