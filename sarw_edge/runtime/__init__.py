"""The device runtime: device files, the node process, the supervisor of
``sarw-edge up`` and the inspection commands (``status``, ``inspect``).

An adapter layer: it may read files, spawn processes and open sessions.
"""
