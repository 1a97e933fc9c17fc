"""Wall-clock benchmarks (DESIGN.md §7): ``python -m benchmarks run SUITE`` / ``report`` / ``gpu``.

The suites (:mod:`benchmarks.suites`) wrap the scripts ``python -m benchmarks.<name>``; the
shared helpers live in :mod:`benchmarks.common`. ``benchmarks/RESULTS.md`` and the README's
headline block are generated from ``benchmarks/results/*.json`` by :mod:`benchmarks.report`.
"""
