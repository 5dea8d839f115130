"""Import the scripts of ``benchmarks/`` (not a package) from the tests."""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def bench_modules(*names: str):
    """The modules ``benchmarks/NAME.py``, imported with that folder on ``sys.path`` for
    the import only."""
    sys.path.insert(0, str(BENCH))
    try:
        return tuple(importlib.import_module(n) for n in names)
    finally:
        sys.path.remove(str(BENCH))
