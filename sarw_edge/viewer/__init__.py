"""Foxglove for the workspace: the scene view's outputs as well-known Foxglove
messages in JSON (:mod:`sarw_edge.viewer.render`, pure), their JSON Schemas
(foxglove-sdk's schemas of those types, :mod:`sarw_edge.viewer.schemas`),
and the live WebSocket server (``foxglove-sdk``, :mod:`sarw_edge.viewer.server`)."""
