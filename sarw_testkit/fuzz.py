"""Fuzz targets: every decoder of outside input, and the inputs to try on them.

A *target* takes bytes and may raise only the project's own errors
(:class:`~sarw_edge.errors.SarwError`): anything else is a bug (an input that
would have crashed a node before the node kit's guard caught it). Targets are
registered by name in :data:`TARGETS`; the short fuzz test of the suite
(``tests/test_fuzz.py``) and ``tools/fuzz.py`` (millions of inputs) run them.
Add one with::

    @target("gateway", corpus=lambda: [b'{"op": "publish", ...}'])
    def fuzz_gateway(data: bytes) -> None: ...

Inputs (:func:`inputs`) are mutations of each target's corpus (real frames,
keys, models, device files: bit flips, byte runs, truncations, splices,
interesting integers), msgpack-packed random trees with hostile values, and
raw random bytes, all from one seeded generator, so a failure is replayed by
its target, seed and index.
"""

from __future__ import annotations

import contextlib
import json
import random
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack

from sarw_edge.errors import SarwError

REPO = Path(__file__).resolve().parents[1]
Target = Callable[[bytes], None]


@dataclass(frozen=True)
class Entry:
    fn: Target
    corpus: Callable[[], list[bytes]]


TARGETS: dict[str, Entry] = {}


def target(name: str, corpus: Callable[[], list[bytes]]) -> Callable[[Target], Target]:
    """Register ``fn`` as the fuzz target ``name`` with its seed ``corpus``."""

    def wrap(fn: Target) -> Target:
        TARGETS[name] = Entry(fn, corpus)
        return fn

    return wrap


# --------------------------------------------------------------------------- corpora


def _vectors(suffix: str) -> list[bytes]:
    return [p.read_bytes() for p in sorted((REPO / "protocols" / "vectors").glob(f"*{suffix}"))]


def _example_keys() -> list[str]:
    from sarw_edge.protocol.examples import example_key, examples

    return [k for f in examples().values() if (k := example_key(f)) is not None]


# --------------------------------------------------------------------------- targets


@target("msgpack", corpus=lambda: _vectors(".msgpack"))
def fuzz_msgpack(data: bytes) -> None:
    """A frame's msgpack bytes (``codec.decode``)."""
    from sarw_edge.protocol.codec import decode

    decode(data)


@target("json", corpus=lambda: _vectors(".json"))
def fuzz_json(data: bytes) -> None:
    """A frame's canonical JSON (``codec.from_json``: inspect, the zenoh CLI codec)."""
    from sarw_edge.protocol.codec import from_json

    from_json(data)


def _sample_corpus() -> list[bytes]:
    return [bytes([i]) + v for i, v in enumerate(_vectors(".msgpack"))]


@target("sample", corpus=_sample_corpus)
def fuzz_sample(data: bytes) -> None:
    """A sample as a bus receives it: a key (picked by the first byte) and a payload."""
    from sarw_edge.protocol.sample import decode_sample

    ks = _KEYS or _KEYS.extend(_example_keys()) or _KEYS
    if data:
        decode_sample(ks[data[0] % len(ks)], data[1:])


_KEYS: list[str] = []


@target("keys", corpus=lambda: [k.encode() for k in _example_keys()])
def fuzz_keys(data: bytes) -> None:
    """A key expression (``keys.parse``)."""
    from sarw_edge.protocol import keys

    keys.parse(data.decode("utf-8", "replace"))


def _model_corpus() -> list[bytes]:
    from sarw_edge.data.models import game_model_bytes

    tri = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    tri += b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    return [b"\x00" + game_model_bytes("tomato"), b"\x01" + tri, b"\x02" + obj]


@target("model", corpus=_model_corpus)
def fuzz_model(data: bytes) -> None:
    """Model bytes (an upload): the first byte picks the format."""
    from sarw_edge.holograms.model import load_model

    if data:
        load_model(data[1:], ("glb", "ply", "obj")[data[0] % 3])


@target("device", corpus=lambda: [p.read_bytes() for p in sorted((REPO / "deploy").glob("*.yaml"))])
def fuzz_device(data: bytes) -> None:
    """A device file's text (``sarw-edge check``/``up``)."""
    from sarw_edge.runtime.device import parse_device

    parse_device(data.decode("utf-8", "replace"), "fuzz.yaml", str(REPO / "deploy"))


def _params_corpus() -> list[bytes]:
    from sarw_edge.kinds import kinds

    return [bytes([i]) + b"{}" for i in range(len(kinds()))]


@target("params", corpus=_params_corpus)
def fuzz_params(data: bytes) -> None:
    """A node's ``--params`` JSON (the first byte picks the kind)."""
    from sarw_edge.kinds import kinds, node_class
    from sarw_edge.runtime.node_proc import load_params

    if data:
        names = kinds()
        load_params(node_class(names[data[0] % len(names)]), data[1:].decode("utf-8", "replace"), "fuzz.params")


def _gateway_corpus() -> list[bytes]:
    from sarw_testkit.gateway_fuzz import corpus

    return corpus()


@target("gateway", corpus=_gateway_corpus)
def fuzz_gateway(data: bytes) -> None:
    """A WebSocket client's frame through the gateway: payload, ops, hub, the
    node's conversions (``sarw_testkit/gateway_fuzz.py``)."""
    from sarw_testkit.gateway_fuzz import fuzz_gateway as one

    one(data)


# --------------------------------------------------------------------------- inputs

_INTS = [0, 1, -1, 127, 128, 255, 256, 2**15, 2**16, 2**31 - 1, 2**31, 2**32, 2**63 - 1, 2**63, 2**64 - 1]


def _tree(rng: random.Random, depth: int = 0) -> Any:
    """A random msgpack-able value with hostile leaves (huge ints, NaN, deep nesting)."""
    r = rng.random()
    if depth > 6 or r < 0.45:
        return rng.choice(
            [
                None,
                True,
                rng.choice(_INTS) * rng.choice([1, -1]) if rng.random() < 0.5 else rng.randint(-(2**63), 2**64 - 1),
                rng.choice([0.0, -0.0, 1e308, -1e308, float("nan"), float("inf"), 1e-320, rng.uniform(-2e3, 2e3)]),
                rng.choice(["", "map", "header", "schema", "x" * rng.randint(0, 40), "\u0000", "sarw/a/b"]),
                rng.randbytes(rng.randint(0, 24)),
            ]
        )
    if r < 0.7:
        return [_tree(rng, depth + 1) for _ in range(rng.randint(0, 4))]
    keys = ["header", "schema", "version", "stamp", "dtype", "shape", "data", "pose", "position", "states"]
    return {
        rng.choice(keys) if rng.random() < 0.7 else f"k{rng.randint(0, 9)}": _tree(rng, depth + 1) for _ in range(4)
    }


def mutate(rng: random.Random, seed: bytes, corpus: list[bytes]) -> bytes:
    """One mutation of ``seed``: flips, runs, cuts, inserts, splices, interesting ints."""
    b = bytearray(seed)
    for _ in range(rng.choice([1, 1, 2, 3, 8])):
        op = rng.randrange(7)
        if not b:
            b += rng.randbytes(rng.randint(1, 8))
        i = rng.randrange(len(b))
        if op == 0:
            b[i] ^= 1 << rng.randrange(8)
        elif op == 1:
            b[i] = rng.choice([0x00, 0xFF, 0x7F, 0x80, 0xC0, 0xC1, 0xCF, 0xD3, 0xDD, 0xDF, 0xCB, 0xC7])
        elif op == 2:
            del b[i : i + rng.randint(1, 16)]
        elif op == 3:
            b[i:i] = rng.randbytes(rng.randint(1, 16))
        elif op == 4:
            other = rng.choice(corpus)
            j = rng.randrange(len(other)) if other else 0
            b[i:] = other[j:]
        elif op == 5:
            n = rng.choice(_INTS) % (1 << 64)
            b[i : i + 8] = n.to_bytes(8, rng.choice(["big", "little"]))
        else:
            del b[i:]
    return bytes(b)


def inputs(name: str, seed: int = 0) -> Iterator[bytes]:
    """The endless, deterministic input stream of target ``name``."""
    rng = random.Random(f"{name}:{seed}")
    corpus = TARGETS[name].corpus() or [b""]
    yield from corpus
    while True:
        r = rng.random()
        if r < 0.75:
            yield mutate(rng, rng.choice(corpus), corpus)
        elif r < 0.9:
            tree = _tree(rng)
            packed = None
            with contextlib.suppress(OverflowError):  # msgpack cannot carry every integer ...
                packed = msgpack.packb(tree, use_bin_type=True)
            if packed is not None and rng.random() < 0.5:
                yield packed
            else:  # ... JSON can (a 400-digit one too)
                yield json.dumps(tree, default=repr, allow_nan=True).encode()
        else:
            yield rng.randbytes(rng.randint(0, 64))


# --------------------------------------------------------------------------- running


@dataclass
class Failure:
    """Inputs that raised what is not a project error, grouped by exception type and place."""

    kind: str
    where: str
    count: int = 0
    first_index: int = -1
    first_input: bytes = b""
    traceback: str = ""


@dataclass
class Report:
    target: str
    seed: int
    inputs: int = 0
    rejected: int = 0
    failures: dict[tuple[str, str], Failure] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failures

    def describe(self) -> str:
        lines = [f"{self.target}: {self.inputs} inputs, {self.rejected} refused, {len(self.failures)} failure kind(s)"]
        for f in self.failures.values():
            lines.append(
                f"  {f.kind} at {f.where}: {f.count}x; first: input #{f.first_index} (seed {self.seed}) "
                f"{f.first_input[:80].hex()}{'...' if len(f.first_input) > 80 else ''}"
            )
            lines.append("    " + f.traceback.strip().replace("\n", "\n    "))
        return "\n".join(lines)


def run(name: str, n: int, seed: int = 0, deadline: Callable[[], bool] | None = None) -> Report:
    """Feed ``n`` inputs of target ``name`` (or until ``deadline()``)."""
    fn = TARGETS[name].fn
    rep = Report(name, seed)
    for i, data in enumerate(inputs(name, seed)):
        if i >= n or (deadline is not None and i % 32 == 0 and deadline()):
            break
        rep.inputs += 1
        try:
            fn(data)
        except SarwError:
            rep.rejected += 1
        except Exception as err:  # the finding: an error outside the project's tree
            tb = traceback.extract_tb(err.__traceback__)
            last = tb[-1] if tb else None
            where = f"{Path(last.filename).name}:{last.lineno}" if last else "?"
            f = rep.failures.setdefault((type(err).__name__, where), Failure(type(err).__name__, where))
            f.count += 1
            if f.first_index < 0:
                f.first_index, f.first_input = i, data
                f.traceback = "".join(traceback.format_exception(type(err), err, err.__traceback__)[-6:])
    return rep
