"""The simulated workspace and the resource-collection game (paper section IV).

An adapter layer (it reads scenario files; everything else takes time and
randomness as parameters):

* :mod:`~sarw_edge.sim.scenario` — scenario YAML (room, furniture, holograms,
  humans, robots), strict;
* :mod:`~sarw_edge.sim.world` — the room's mesh, footprints, hologram models,
  the collection table;
* :mod:`~sarw_edge.sim.traits` — the simulated human's parameters with their
  published sources, drawn per trial;
* :mod:`~sarw_edge.sim.eyes` — the human's own perception: the VPT core on
  ground truth;
* :mod:`~sarw_edge.sim.human` — the human's behaviour (scan, notice, walk,
  grab, carry, search);
* :mod:`~sarw_edge.sim.base` — a differential-drive base with TurtleBot2
  limits, following paths;
* :mod:`~sarw_edge.sim.camera` — a ray-cast RGB-D camera;
* :mod:`~sarw_edge.sim.referee` — the game's rules: when a hologram counts as
  collected, when the game ends;
* :mod:`~sarw_edge.sim.study` — the paper's between-subject study under the
  lockstep driver; :mod:`~sarw_edge.sim.figures` its plots;
* :mod:`~sarw_edge.sim.cli` — ``sarw-edge sim ...``.

The simulated devices are nodes in :mod:`sarw_edge.nodes` (``sim-headset``,
``sim-human``, ``sim-robot``, ``game-referee``); the robot's decisions are the
``robot-agent`` node, the same on a real robot.
"""
