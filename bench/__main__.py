"""``python -m bench`` (or ``make bench``): every benchmark, one streaming table
(:mod:`bench.runner`; ``--help`` for ``--quick``, ``--only``, ``--json``, ``--list``)."""

from __future__ import annotations

import sys

from bench.runner import main
from bench.sections import SECTIONS

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:], SECTIONS, sys.stdout, sys.stderr))
