"""Wall-clock benchmarks (DESIGN.md §7): ``python -m benchmarks.<name> --out ...``.

Shared helpers live in :mod:`benchmarks.common`; recorded numbers in ``benchmarks/RESULTS.md``
(GPU numbers from the device machine, CPU numbers relative only).
"""
