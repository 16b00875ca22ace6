"""The workspace model: the room, its furniture, the table and its free
slots, floor footprints, the room's map, and the game played in it.

Pure data and geometry, shared by the simulation and by the nodes that run on
real devices (``robot-agent``, ``game-referee``); nothing here imports
:mod:`sarw_edge.sim` or any node (``tests/test_layers.py``).

* :mod:`~sarw_edge.workspace.game` — the game: the drop zone, its slots, the
  holograms to collect (a game file of its own);
* :mod:`~sarw_edge.workspace.maps` — map sources as the planner's occupancy
  grid: a scenario's room, a room mesh, a ROS map_server map;
* :mod:`~sarw_edge.workspace.scenario` — scenario YAML (a room and a game
  bundled, with the simulated humans and robots), strict;
* :mod:`~sarw_edge.workspace.world` — a scenario's room mesh, footprints,
  hologram models, the collection table and its slots;
* :mod:`~sarw_edge.workspace.referee` — the game's rules: when a hologram
  counts as collected, when the game ends;
* :mod:`~sarw_edge.workspace.files` — every file this package reads or
  writes (scenarios, game files, map_server maps, meshes).
"""
