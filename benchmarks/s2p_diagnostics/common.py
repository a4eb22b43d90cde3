"""What the diagnostics share: where results go and how figures are written."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"


def _pct(v) -> str:
    return f"{100 * v:.1f}%"
