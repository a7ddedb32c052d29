"""Studies: Monte-Carlo sweeps of lockstep flights over starts, gains and plants (``gcs-hybrid
sweep``), flown in chunks on the batched simulator, in this process or on Dask.

Data path: off line, beside the simulator (:mod:`gcs_hybrid.sim`). ``spec`` reads a sweep spec
(YAML -> frozen dataclasses, validated like the configs); ``expand`` turns it into each flight's
config overrides, a pure function of (spec, flight index), so any flight replays alone as
``gcs-hybrid sim BASE --set k=v ...``; ``metrics`` reads a flight's control table by name;
``chunks`` keeps the per-chunk result files (atomic, so a killed sweep resumes) and
``results.csv``; ``runner`` flies a chunk and runs the sweep; ``execution`` runs the chunks in
this process or on a Dask cluster; ``report`` is the summary, the progress line and the table;
``command`` is ``gcs-hybrid sweep``.
"""
