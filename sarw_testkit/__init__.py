"""Support for the tests and the benchmarks: real processes and sessions
(:mod:`sarw_testkit.procs`), network namespaces, the fuzz targets, the import
graph of the layer contract, Foxglove and raw WebSocket clients.

Installed with the project (``pip install -e .``), so ``tests/`` and
``tools/`` import it as ``sarw_testkit`` without touching ``sys.path``. It is
not part of the runtime: nothing under ``sarw_edge/`` imports it.
"""
