"""Benchmark scripts of ambicap, run from the repository root as ``python -m benchmarks.<name>``.

Each prints its figures and writes JSON to ``benchmarks/results/`` (or to the
folder named by ``AMBICAP_BENCH_RESULTS``) with ``_common.write_json``; each has a
``--smoke`` mode (a few frames, one repeat) that ``tests/test_benchmarks.py`` runs so
that none rots. The scenes are in one registry (:mod:`benchmarks.scenes`), and the
tracking benchmarks track them with one runner (:mod:`benchmarks.runner`).
"""
