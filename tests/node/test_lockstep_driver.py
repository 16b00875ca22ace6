"""The lockstep driver, the in-memory bus and the node base, with a pair of nodes."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from sarw_edge.bus.base import Deferred
from sarw_edge.errors import BusError, ConfigError
from sarw_edge.node import Lockstep, Node, SimClock, parse_params
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Frame,
    Header,
    HeadPose,
    HologramStates,
    NodeHealth,
    NodePresence,
    Pose,
)


@dataclass(frozen=True)
class PubParams:
    rate_hz: float = 10.0
    human_id: str = "h1"


class Pub(Node[PubParams]):
    KIND = "test-pub"
    Params = PubParams

    def start(self) -> None:
        self.tick_hz = self.params.rate_hz
        self.noise: list[float] = []

    def tick(self, now: float) -> None:
        x = float(self.rng.normal())
        self.noise.append(x)
        hid = self.params.human_id
        self.publish(
            self.key("human.head", human_id=hid), HeadPose(self.header(f"holo/{hid}"), hid, Pose((now, x, 0.0)))
        )


class Sub(Node[PubParams]):
    KIND = "test-sub"
    Params = PubParams

    def start(self) -> None:
        self.got: list[tuple[float, float]] = []
        self.replies: list[list[tuple[str, Frame]]] = []
        self.live: list[tuple[str, bool]] = []
        self.subscribe(self.pattern("human.head"), HeadPose, self.on_head)
        self.queryable(
            self.pattern("coord.snapshot"), lambda k, p: [(k, HologramStates(self.header(), [], snapshot=True))]
        )
        self.watch(self.pattern("live"), lambda k, alive: self.live.append((k, alive)))

    def on_head(self, key: str, frame: HeadPose) -> None:
        self.got.append((self.clock.now(), frame.pose.position[0]))


def test_pair_of_nodes_in_lockstep() -> None:
    ls = Lockstep(workspace="t", seed=3)
    sub = ls.add(Sub, "sub")
    ls.add(Pub, "pub", {"rate_hz": 5.0})
    ls.run_until(1.0)
    # ticks at 0, 0.2, ..., 1.0; each frame handled in the instant it was sent
    assert [round(t, 6) for t, _ in sub.got] == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert all(abs(t - x) < 1e-9 for t, x in sub.got)
    assert ls.clock.now() == pytest.approx(1.0)


def test_same_seed_same_run_and_other_seed_differs() -> None:
    def run(seed: int) -> list[float]:
        ls = Lockstep(seed=seed)
        pub = ls.add(Pub, "pub")
        ls.run_until(0.5)
        return pub.noise

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_request_reply_and_liveliness() -> None:
    ls = Lockstep(workspace="t")
    sub = ls.add(Sub, "sub")
    pub = ls.add(Pub, "pub")
    answers: list[list[tuple[str, Frame]]] = []
    pub.request(keys.key("t", "coord.snapshot"), None, answers.append)
    ls.settle()
    assert len(answers) == 1 and isinstance(answers[0][0][1], HologramStates) and answers[0][0][1].snapshot
    token = pub.token_key
    assert (token, True) in sub.live
    ls.kill("pub")
    assert sub.live[-1] == (token, False)


def test_bad_frames_are_counted_and_the_node_goes_on() -> None:
    ls = Lockstep(workspace="t")
    sub = ls.add(Sub, "sub")
    health: list[NodeHealth] = []
    watcher = ls.add(Pub, "watch", {"rate_hz": 0.0})
    watcher.subscribe(keys.pattern("t", "health"), NodeHealth, lambda k, f: health.append(f))
    bus = ls.network.endpoints[-1]
    bus.publish_bytes("sarw/t/human/h1/head", b"\xc1")  # not msgpack
    good = HeadPose(watcher.header(), "h2", Pose())
    bus.publish("sarw/t/human/h1/head", good)  # id in key disagrees with the frame
    bad_quat = HeadPose(watcher.header(), "h1", Pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0)))
    bus.publish("sarw/t/human/h1/head", bad_quat)
    ls.settle()
    assert sub.rejections.counts == {"msgpack": 1, "key_id": 1, "quat:pose.orientation": 1}
    bus.publish("sarw/t/human/h1/head", HeadPose(watcher.header(), "h1", Pose()))
    ls.run_until(1.5)
    assert len(sub.got) == 1
    mine = [h for h in health if h.node_id == "sub"]
    assert mine and mine[-1].rejected["key_id"] == 1 and mine[-1].state == "running"


def test_sim_clock_never_goes_back() -> None:
    c = SimClock(5.0)
    with pytest.raises(ValueError):
        c.set(4.0)


def test_params_are_strict() -> None:
    assert parse_params(PubParams, {"rate_hz": 2}) == PubParams(rate_hz=2.0)
    with pytest.raises(ConfigError, match="unknown field 'rate'"):
        parse_params(PubParams, {"rate": 2}, "pub.params")
    with pytest.raises(ConfigError, match=r"pub.params.rate_hz: expected a number"):
        parse_params(PubParams, {"rate_hz": "fast"}, "pub.params")


def test_late_joiners_ask_who_is_there() -> None:
    ls = Lockstep(workspace="t")
    ls.add(Sub, "sub")
    ls.add(Pub, "pub")
    late = ls.add(Pub, "late")
    answers: list[list[tuple[str, Frame]]] = []
    late.request(keys.pattern("t", "presence"), None, answers.append)
    ls.settle()
    kinds = {f.node_id: f.kind for _, f in answers[0] if isinstance(f, NodePresence)}
    assert kinds == {"sub": "test-sub", "pub": "test-pub", "late": "test-pub"}


class Later(Node[PubParams]):
    """Answers snapshot queries on its next tick."""

    KIND = "test-later"
    Params = PubParams

    def start(self) -> None:
        self.tick_hz = self.params.rate_hz
        self.held: list[Deferred] = []
        self.queryable(self.key("coord.snapshot"), self.on_query)

    def on_query(self, key: str, payload: Frame | None) -> Deferred:
        d = Deferred()
        self.held.append(d)
        return d

    def tick(self, now: float) -> None:
        for d in self.held:
            d.finish([(self.key("coord.snapshot"), HologramStates(self.header(), [], snapshot=True))])
        self.held.clear()


def test_a_deferred_answer_arrives_when_the_handler_finishes() -> None:
    ls = Lockstep(workspace="t")
    later = ls.add(Later, "later", {"rate_hz": 2.0})
    asker = ls.add(Pub, "asker", {"rate_hz": 0.0})
    got: list[tuple[float, int]] = []
    ls.run_until(0.1)
    asker.request(keys.key("t", "coord.snapshot"), None, lambda rs: got.append((ls.clock.now(), len(rs))))
    ls.settle()
    assert got == [] and len(later.held) == 1
    ls.run_until(0.6)
    assert got == [(0.5, 1)]  # answered by the tick at 0.5 s


def test_latest_subscriptions_keep_only_the_newest_frame_per_key() -> None:
    ls = Lockstep(workspace="t")
    got: list[tuple[str, float]] = []
    listener = ls.add(Pub, "listener", {"rate_hz": 0.0})
    listener.subscribe(
        keys.pattern("t", "human.head"), HeadPose, lambda k, f: got.append((f.human_id, f.pose.position[0])), True
    )
    sender = ls.network.endpoint("t", "sender")
    for i in range(5):
        for hid in ("h1", "h2"):
            sender.publish(
                keys.key("t", "human.head", human_id=hid), HeadPose(Header(), hid, Pose((float(i), 0.0, 0.0)))
            )
    ls.settle()
    assert got == [("h1", 4.0), ("h2", 4.0)]  # one per key, the newest, in first-arrival order


def test_a_request_times_out_in_simulated_time() -> None:
    """A deferred answer that never comes: the request gets [] at its timeout."""
    ls = Lockstep(workspace="t")
    later = ls.add(Later, "later", {"rate_hz": 0.0})  # never ticks: never answers
    asker = ls.add(Pub, "asker", {"rate_hz": 0.0})
    got: list[tuple[float, int]] = []
    asker.request(keys.key("t", "coord.snapshot"), None, lambda rs: got.append((ls.clock.now(), len(rs))), timeout=0.5)
    ls.settle()
    assert got == [] and len(later.held) == 1
    ls.run_until(1.0)
    assert got == [(0.5, 0)]
    later.held[0].finish([])  # too late: nothing more arrives
    ls.settle()
    assert got == [(0.5, 0)]


def test_a_partition_stops_frames_queries_and_tokens_across_it_until_healed() -> None:
    """Cut ``pub`` off: its frames stop reaching ``sub``, a query from it finds
    no queryable, and ``sub`` sees its token go (a token declared on sub's
    side meanwhile shows at once); healed, all come back."""
    ls = Lockstep(workspace="t")
    sub = ls.add(Sub, "sub")
    pub = ls.add(Pub, "pub", {"rate_hz": 5.0})
    ls.run_until(0.4)
    before = len(sub.got)
    assert before == 3 and (pub.token_key, True) in sub.live
    ls.partition(["pub"])
    assert sub.live[-1] == (pub.token_key, False)
    answers: list[int] = []
    pub.request(keys.key("t", "coord.snapshot"), None, lambda rs: answers.append(len(rs)))
    late = ls.network.endpoint("t", "late")  # joins on the side of the rest
    late_token = keys.key("t", "live", device_id="d", node_id="late", incarnation="i1")
    late.declare_token(late_token)
    ls.run_until(1.0)
    assert len(sub.got) == before and answers == [0]
    assert sub.live[-1] == (late_token, True)
    with pytest.raises(BusError):
        ls.partition(["sub"])  # one cut at a time
    ls.heal()
    assert sub.live[-1] == (pub.token_key, True)
    ls.run_until(1.4)
    assert [round(t, 6) for t, _ in sub.got[before:]] == [1.2, 1.4]
    pub.request(keys.key("t", "coord.snapshot"), None, lambda rs: answers.append(len(rs)))
    ls.settle()
    assert answers == [0, 1]


def test_an_answer_in_flight_when_the_link_is_cut_is_lost() -> None:
    ls = Lockstep(workspace="t")
    ls.add(Sub, "sub")
    asker = ls.add(Pub, "asker", {"rate_hz": 0.0})
    got: list[int] = []
    asker.request(keys.key("t", "coord.snapshot"), None, lambda rs: got.append(len(rs)), timeout=0.5)
    ls.network.partition(["asker"])  # asked, not yet answered
    ls.settle()
    assert got == []
    ls.run_until(1.0)
    assert got == [0]  # the timeout answered
