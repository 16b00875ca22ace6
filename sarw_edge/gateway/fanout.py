"""The coordinator's hologram states as each headset's messages (sans I/O).

A state goes to every holograms route of every headset (or of one, when
only its alignment changed), in that headset's world (:class:`Alignments`)
and axes, stamped in its time binding, to topics someone subscribes to:

* a per-hologram route (``/{human_id}/hologram/{hologram_id}``): one pose
  message per state;
* a TransformStamped-list route (TFMessage, naming holograms by
  ``child_frame_id``): the changed transforms only, so a change costs what
  changed, not the table; a client keeping only the newest message (ROS#'s
  ``queue_length`` 1) that dropped one gets the whole table with the
  coordinator's next keepalive (:meth:`Fanout.tables`);
* another route without ``{hologram_id}`` (TransformStamped): one message per
  state.

A new subscriber gets what is current (:meth:`Fanout.current`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from sarw_edge.gateway import rosmsg
from sarw_edge.gateway.mapping import Bound, Mapping, Role, Route
from sarw_edge.gateway.payload import dumps
from sarw_edge.gateway.rosmsg import StampedPose
from sarw_edge.gateway.world import Alignments
from sarw_edge.protocol.frames import HologramState


class Fanout:
    def __init__(self, routes: Mapping, aligned: Alignments, has_subscribers: Callable[[str], bool]) -> None:
        self.routes = routes
        self.aligned = aligned
        #: whether the hub has subscribers of a topic (nothing is made for none)
        self.has_subscribers = has_subscribers

    def pose_for(self, r: Route, st: HologramState, now: float) -> StampedPose:
        """``st``'s pose in ``r``'s headset world."""
        return StampedPose(self.aligned.to_world(r.human_id, st.pose), r.world_frame, now, st.hologram_id)

    def changed(self, states: list[HologramState], human_id: str | None, now: float) -> list[tuple[str, str]]:
        """(topic, msg_json) of ``states`` for every hologram route (of ``human_id``)."""
        out: list[tuple[str, str]] = []
        for r in self.routes.of_role(Role.HOLOGRAMS, human_id):
            style = r.headset.time
            if r.per_hologram:
                for st in states:
                    topic = r.topic_for(st.hologram_id)
                    if st.removed or not self.has_subscribers(topic):
                        continue
                    msg = rosmsg.msg_from_stamped_pose(r.type, self.pose_for(r, st, now), r.axes, style)
                    out.append((topic, dumps(msg)))
            elif self.has_subscribers(r.template):
                sps = [self.pose_for(r, st, now) for st in states if not st.removed]
                if not sps:
                    continue
                if r.type == rosmsg.TF_MESSAGE:
                    out.append((r.template, dumps(rosmsg.msg_from_tf(sps, r.axes, style))))
                else:
                    out += [(r.template, dumps(rosmsg.msg_from_stamped_pose(r.type, sp, r.axes, style))) for sp in sps]
        return out

    def tables(self, table: Iterable[HologramState], now: float) -> list[tuple[str, str]]:
        """The whole table to every TransformStamped-list route someone
        subscribes to (at the coordinator's keepalive): what a client dropped
        comes back."""
        live = [st for st in table if not st.removed]
        out: list[tuple[str, str]] = []
        for r in self.routes.of_role(Role.HOLOGRAMS):
            if r.per_hologram or r.type != rosmsg.TF_MESSAGE or not self.has_subscribers(r.template):
                continue
            if live:
                sps = [self.pose_for(r, st, now) for st in live]
                out.append((r.template, dumps(rosmsg.msg_from_tf(sps, r.axes, r.headset.time))))
        return out

    def current(self, b: Bound, table: dict[str, HologramState], now: float) -> tuple[str, list[str]]:
        """(topic, messages) of what is current, for a new subscriber of ``b``'s topic."""
        r = b.route
        if r.per_hologram:
            states = [table[b.hologram_id]] if b.hologram_id in table else []
        else:
            states = list(table.values())
        style = r.headset.time
        if not states:
            msgs: list[str] = []
        elif r.type == rosmsg.TF_MESSAGE and not r.per_hologram:
            msgs = [dumps(rosmsg.msg_from_tf([self.pose_for(r, s, now) for s in states], r.axes, style))]
        else:
            msgs = [
                dumps(rosmsg.msg_from_stamped_pose(r.type, self.pose_for(r, s, now), r.axes, style)) for s in states
            ]
        return r.topic_for(b.hologram_id), msgs
