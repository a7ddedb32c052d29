"""The GO / NO-GO checks before arming, one set for ``gcs-hybrid fly --dry-run`` and for every
flight: what was observed over the dry-run window (:mod:`.observations`), the checks by concern
(:mod:`.link_checks`, :mod:`.mocap_checks`, :mod:`.flight_checks`, :mod:`.vehicle_checks`: pure
functions of the observations and the config, each returning a :class:`.verdict.CheckResult`),
all of them (:func:`.evaluate.evaluate`), the table (:func:`.verdict.table`), and the observer
that gathers the observations from the live connections (:mod:`.observe`)."""
