"""All the GO / NO-GO checks of one set of observations, in the table's order: link, mocap,
flight, vehicle (pure)."""

from __future__ import annotations

from gcs_hybrid.config import Config
from gcs_hybrid.preflight.flight_checks import FLIGHT_CHECKS
from gcs_hybrid.preflight.link_checks import LINK_CHECKS
from gcs_hybrid.preflight.mocap_checks import mocap_checks
from gcs_hybrid.preflight.observations import Observations
from gcs_hybrid.preflight.vehicle_checks import vehicle_checks
from gcs_hybrid.preflight.verdict import CheckResult


def evaluate(obs: Observations, cfg: Config) -> list[CheckResult]:
    """Every check's row; ``cfg`` as flown (:func:`gcs_hybrid.flight.flight.flight_config`)."""
    return [*(check(obs.link, cfg) for check in LINK_CHECKS), *mocap_checks(obs, cfg),
            *(check(obs, cfg) for check in FLIGHT_CHECKS), *vehicle_checks(obs, cfg)]
