"""Shared manipulation, the robot's side (paper section III-D).

* :mod:`~sarw_edge.manipulation.interaction`: may the robot take it?
  :class:`GroundRule` (floor circles of the circumscribed spheres, each
  enlarged by 20%: ``GroundRule(radius=0.3).reachable(T_map_base, T_map_holos,
  centers_model, radii) -> (n,) bool``) and :class:`ManipulatorReach` (python-fcl,
  end-effector geometry against the hologram's mesh BVH:
  ``ManipulatorReach(EndEffector("sphere", (0.04,))).touches(T_map_ee,
  T_map_holo, model_hash, vertices, faces) -> bool``).
* :mod:`~sarw_edge.manipulation.carry`: :class:`Carry`, the state machine
  ``IDLE -> CLAIMING -> CARRYING -> RELEASING -> IDLE`` with a fixed grasp
  offset: ``start(hid, T_map_robot, T_map_holo)``, ``granted()`` /
  ``refused()``, ``follow(T_map_robot, now) -> Pose | None`` (the
  HologramMove poses, at ``rate_hz``), ``put_down(...) -> Pose | None``,
  ``released()``, ``lost()``.
* :mod:`~sarw_edge.manipulation.client`: :class:`ClaimClient`, the claim
  protocol sans I/O (build OwnershipClaim / OwnershipRelease, read replies and
  ``coord/ownership`` events, retry pending claims; statuses PENDING,
  GRANTED, REFUSED (with ``owner``), RELEASING, RELEASED, LOST).
* :mod:`~sarw_edge.manipulation.link`: :class:`ClaimLink`, a ClaimClient wired
  to a node: ``ClaimLink(node, AgentKind.ROBOT, on_change=cb)``, then
  ``claim(hid)``, ``release(hid, pose)``, ``tick(now)`` from the node's tick,
  ``status(hid)``; ``cb(view)`` runs on status changes.

A robot agent's loop: when ``reachable`` says so, ``carry.start(...)`` and
``link.claim(hid)``; on GRANTED ``carry.granted()``; every tick publish
``HologramMove(hid, agent_id, carry.follow(T_map_robot, now))`` on
``hologram/<hid>/move/<agent_id>`` when not None; to put down, ``pose =
carry.put_down(...)`` and ``link.release(hid, pose)``; on RELEASED
``carry.released()``; on LOST ``carry.lost()``.
"""

from sarw_edge.manipulation.carry import Carry, CarryError, CarryState
from sarw_edge.manipulation.client import ClaimClient, ClaimStatus, ClaimView, Outgoing
from sarw_edge.manipulation.interaction import (
    DEFAULT_ENLARGE,
    EndEffector,
    GroundRule,
    ManipulatorReach,
    floor_circles_touch,
    sphere_centers_in_map,
)
from sarw_edge.manipulation.link import ClaimLink

__all__ = [
    "DEFAULT_ENLARGE",
    "Carry",
    "CarryError",
    "CarryState",
    "ClaimClient",
    "ClaimLink",
    "ClaimStatus",
    "ClaimView",
    "EndEffector",
    "GroundRule",
    "ManipulatorReach",
    "Outgoing",
    "floor_circles_touch",
    "sphere_centers_in_map",
]
