"""The measurements of benchmarks/sketch2pm_diagnostics.py, by theme."""
