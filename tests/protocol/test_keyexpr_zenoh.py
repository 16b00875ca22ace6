"""Key expressions as zenoh has them: ``keys.intersects``, ``keys.includes``,
``keys.check_keyexpr`` and the in-memory bus's delivery, with zenoh's own
``KeyExpr`` as the oracle (tests may import zenoh; the package only in
``bus/zenoh_bus.py``)."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import pytest
import zenoh
from hypothesis import assume, given
from hypothesis import strategies as st

from sarw_edge.bus.memory import MemoryNetwork
from sarw_edge.errors import KeyExprError
from sarw_edge.protocol import keys
from tests.protocol.settings import protocol_settings


def _zenoh(fn: Callable[[str], zenoh.KeyExpr], text: str) -> str | None:
    """``str(fn(text))``, or None when zenoh refuses the text (a ZError, or a
    Rust panic: zenoh 1.x's autocanonize panics on ``a$*$*``)."""
    try:
        return str(fn(text))
    except zenoh.ZError:
        return None
    except BaseException as err:  # pyo3's PanicException derives from BaseException
        if type(err).__name__ != "PanicException":
            raise
        assume(False)
        return None


def canon(text: str) -> str | None:
    """zenoh's canonical form of ``text``, or None when zenoh refuses it."""
    return _zenoh(zenoh.KeyExpr.autocanonize, text)


# chunks: literals (verbatim ones among them), wildcards, and "$*" globs (no
# "$*$*", which zenoh's canonizer panics on)
LITERALS = st.sampled_from(["a", "b", "ab", "ba", "aab", "@a", "@b"])
PART = st.sampled_from(["a", "b", "ab", "@"])
GLOB = st.tuples(
    st.sampled_from(["", "a", "@", "ab"]), st.lists(PART, max_size=2), st.sampled_from(["", "b", "ab"])
).map(lambda t: "$*".join([t[0], *t[1], t[2]]))
CHUNK = st.one_of(LITERALS, st.sampled_from(["*", "**"]), GLOB)
EXPR = st.lists(CHUNK, min_size=1, max_size=5).map("/".join)


@st.composite
def canonical(draw: st.DrawFn) -> str:
    c = canon(draw(EXPR))
    assume(c is not None)
    assert c is not None
    return c


@protocol_settings(scale=2)
@given(canonical(), canonical())
def test_intersects_and_includes_agree_with_zenoh(a: str, b: str) -> None:
    za, zb = zenoh.KeyExpr(a), zenoh.KeyExpr(b)
    assert keys.intersects(a, b) is za.intersects(zb), (a, b)
    assert keys.includes(a, b) is za.includes(zb), (a, b)
    assert keys.includes(b, a) is zb.includes(za), (b, a)


@protocol_settings(scale=2)
@given(st.text(alphabet="ab@*$/#?", min_size=0, max_size=10))
def test_check_keyexpr_refuses_what_zenoh_refuses(text: str) -> None:
    if _zenoh(zenoh.KeyExpr, text) is not None:
        assert keys.check_keyexpr(text) == text
    else:
        with pytest.raises(KeyExprError):
            keys.check_keyexpr(text)


def _small_set() -> list[str]:
    """Every canonical expression of up to three chunks of a few kinds."""
    chunks = ["a", "b", "*", "**", "$*b", "@a"]
    out = {canon("/".join(c)) for n in (1, 2, 3) for c in itertools.product(chunks, repeat=n)}
    return sorted(x for x in out if x is not None)


def test_every_pair_of_a_small_set_agrees_with_zenoh() -> None:
    """Exhaustively (about 180 expressions, 30,000 pairs), including the cases
    the in-memory bus got wrong before (``*`` against ``a/**``: no common key;
    ``$*b`` against ``**/b``: ``b``)."""
    exprs = _small_set()
    assert len(exprs) > 150
    z = {e: zenoh.KeyExpr(e) for e in exprs}
    bad = [(a, b) for a, b in itertools.product(exprs, exprs) if keys.intersects(a, b) is not z[a].intersects(z[b])]
    assert bad == []
    bad = [(a, b) for a, b in itertools.product(exprs, exprs) if keys.includes(a, b) is not z[a].includes(z[b])]
    assert bad == []
    assert not keys.intersects("*", "a/**") or zenoh.KeyExpr("*").intersects(zenoh.KeyExpr("a/**"))


def test_the_memory_bus_delivers_and_routes_as_zenoh_intersects() -> None:
    """One subscriber, queryable and liveliness watcher per expression; a put,
    a query and a token on each: who gets what is zenoh's intersection."""
    exprs = [e for e in _small_set() if e.count("/") <= 1]
    z = {e: zenoh.KeyExpr(e) for e in exprs}
    net = MemoryNetwork()
    got: set[tuple[str, str, str]] = set()
    subs = []
    for i, e in enumerate(exprs):
        bus = net.endpoint("w", f"n{i}")
        bus.subscribe_raw(e, lambda k, d, enc, e=e: got.add(("put", e, k)))
        bus.declare_queryable(e, lambda k, f, e=e: got.add(("query", e, k)) or [])  # type: ignore[func-returns-value]
        bus.watch_liveliness(e, lambda k, alive, e=e: got.add(("token", e, k)), history=False)
        subs.append(bus)
    src = net.endpoint("w", "src")
    for k in exprs:
        src.publish_bytes(k, b"x")
        src.request(k, None, lambda replies: None)
        src.declare_token(k)
    for _ in range(3):
        for bus in [*subs, src]:
            bus.inbox.drain()
    for what in ("put", "query", "token"):
        want = {(what, e, k) for e in exprs for k in exprs if z[e].intersects(z[k])}
        have = {g for g in got if g[0] == what}
        assert have == want, (what, sorted(want ^ have)[:5])


def test_the_memory_bus_refuses_what_zenoh_refuses() -> None:
    bus = MemoryNetwork().endpoint("w", "n")
    for bad in ("a//b", "a/**/**", "a/$*", "a/b*", ""):
        with pytest.raises(KeyExprError):
            bus.subscribe_raw(bad, lambda k, d, e: None)
        with pytest.raises(KeyExprError):
            bus.publish_bytes(bad, b"")
