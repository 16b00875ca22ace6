"""Recordings of a workspace: MCAP files (the ``mcap`` package) that keep every
frame's own bytes, the answers of the queries nodes need at start, and the
derived Foxglove channels; reading them back whole or damaged; replaying
them live or under the lockstep driver (``sarw-edge record``, ``replay``)."""
