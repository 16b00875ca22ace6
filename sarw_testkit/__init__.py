"""Support for the tests and the benchmarks: real processes and sessions
(:mod:`sarw_testkit.procs`), network namespaces, the fuzz targets, the import
graph of the layer contract, Foxglove and raw WebSocket clients, the headset
app's browser harness (:mod:`sarw_testkit.browser`), the three-host lab in
network namespaces (:mod:`sarw_testkit.lab`) and a reference quaternion
formula (:mod:`sarw_testkit.quat_numpy`).

Installed with the project (``pip install -e .``), so ``tests/`` and
``tools/`` import it as ``sarw_testkit`` without touching ``sys.path``. It is
not part of the runtime: nothing under ``sarw_edge/`` imports it.
"""
