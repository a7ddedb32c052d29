"""The controller a config names (``controller.kind``): the hybrid law, its discontinuous
variant (the same evaluator with h = sign(eta1)), or a baseline of
:mod:`gcs_hybrid.control.baselines`; one flight or a batch."""

from __future__ import annotations

from collections.abc import Sequence

from gcs_hybrid.config import Config
from gcs_hybrid.control.baselines.batch import BatchBaseline
from gcs_hybrid.control.baselines.cascade import BatchCascadeController
from gcs_hybrid.control.baselines.geometric import BatchGeometricController
from gcs_hybrid.control.baselines.single import BaselineController
from gcs_hybrid.control.batch_controller import BatchHybridController
from gcs_hybrid.control.controller import HybridController

_BASELINES: dict[str, type[BatchBaseline]] = {"geometric": BatchGeometricController,
                                               "cascade": BatchCascadeController}


def make_controller(cfg: Config) -> HybridController | BaselineController:
    """The single-flight controller of ``cfg`` (``update(t, p, v, R, w, ref) -> Command``)."""
    kind = cfg.controller.kind
    if kind in _BASELINES:
        return BaselineController(_BASELINES[kind]([cfg]))
    return HybridController(cfg)


def make_batch_controller(cfgs: Sequence[Config]) -> BatchHybridController | BatchBaseline:
    """The batched controller of ``cfgs`` (one kind for all: a one-line ValueError otherwise);
    ``update(t, p, v, R, w, ref, active) -> BatchCommand``."""
    kinds = sorted({c.controller.kind for c in cfgs})
    if len(kinds) > 1:
        raise ValueError(f"controller.kind: the flights of one batch need the same value, got "
                         f"{kinds}")
    if kinds and kinds[0] in _BASELINES:
        return _BASELINES[kinds[0]](cfgs)
    return BatchHybridController(cfgs)
