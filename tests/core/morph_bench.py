"""benchmarks/bench_morph.py for the core morph tests (its libmorph binding, meshes and line sets), loaded once."""
from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]


@lru_cache(maxsize=None)
def bench_module() -> ModuleType:
    """benchmarks/bench_morph.py as a module."""
    spec = importlib.util.spec_from_file_location("bench_morph", ROOT / "benchmarks" / "bench_morph.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
