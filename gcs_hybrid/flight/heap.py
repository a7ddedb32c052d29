"""The cyclic garbage collector's pauses kept out of the real-time loops (the ground station's
control loop, the SITL vehicle's physics).

A full collection scans every object the process holds: in a test worker that had run other
tests (111,735 objects) one took up to 65 ms, three control periods, whenever it came.
:func:`frozen_heap` collects once before the loop and freezes what is left
(``gc.freeze``): the collections during the loop then scan only what the loop itself keeps, and
its short-lived arrays go by reference counting. The heap is unfrozen afterwards, so that a
process that goes on with other work collects as before. ``gc.freeze`` is the process's: two
loops in one process share it, and the first to end unfreezes it for both (their collections
then cost as before, nothing else changes).
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Run the block with the objects that exist when it starts out of the collector's scans."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
