"""What the diagnostics share: where results go and how figures are written."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"


def _pct(v) -> str:
    return f"{100 * v:.1f}%"


def _floor_rows(d: dict, names) -> list[str]:
    """A floor table's rows: each of ``names`` that applies, then the pooled row."""
    ts = d["tolerances"]
    rows = [f"| {name} | {d['applies'][name]} | " + " | ".join(_pct(d["floor"][str(t)][name]) for t in ts)
            + f" | {_pct(d['shipped_error'][name]) if name in d['shipped_error'] else '-'} |"
            for name in names if d["applies"].get(name)]
    return rows + ["| all (pooled, as the regression error) | - | "
                   + " | ".join(_pct(d["pooled"][str(t)]) for t in ts) + " | - |", ""]
