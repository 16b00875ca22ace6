"""Hypothesis strategies for every frame, built from the field annotations."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from enum import Enum
from typing import Any

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sarw_edge.protocol.codec import INT_MAX, INT_MIN
from sarw_edge.protocol.frames import Frame, Header
from sarw_edge.protocol.types import ArraySpec, Bound, QuatSpec

finite = st.floats(allow_nan=False, allow_infinity=False)
text = st.text(max_size=12)


def _unit(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    n = math.sqrt(sum(x * x for x in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


quats = st.tuples(*[st.floats(-1.0, 1.0) for _ in range(4)]).filter(lambda q: sum(x * x for x in q) > 1e-6).map(_unit)


def _array(spec: ArraySpec) -> st.SearchStrategy[Any]:
    def build(dtype: str, shape_spec: tuple[int | None, ...]) -> st.SearchStrategy[Any]:
        dims = [st.integers(0, 4) if n is None else st.just(n) for n in shape_spec]
        dt = np.dtype(dtype)
        elements = st.floats(width=32, allow_nan=False, allow_infinity=False) if dt.kind == "f" else None
        return st.tuples(*dims).flatmap(lambda shape: hnp.arrays(dt, shape, elements=elements))

    return st.sampled_from([(d, s) for d in spec.dtypes for s in spec.shapes]).flatmap(lambda ds: build(*ds))


def _bounded(b: Bound, integer: bool) -> st.SearchStrategy[Any]:
    if integer:
        lo = INT_MIN if b.lo is None else int(b.lo) + (1 if b.lo_open else 0)
        return st.integers(lo, INT_MAX if b.hi is None else int(b.hi))
    return st.floats(b.lo, b.hi, allow_nan=False, allow_infinity=False, exclude_min=b.lo_open)


def for_type(tp: Any) -> st.SearchStrategy[Any]:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        base, *meta = typing.get_args(tp)
        bounds = [m for m in meta if isinstance(m, Bound)]
        if bounds:
            (b,) = bounds
            if "vec3" in meta:
                return st.tuples(*[_bounded(b, False)] * 3)
            return _bounded(b, base is int)
        for m in meta:
            if isinstance(m, ArraySpec):
                return _array(m)
            if isinstance(m, QuatSpec):
                return quats
            if m == "vec3":
                return st.tuples(finite, finite, finite)
        return for_type(base)
    if origin in (typing.Union, types.UnionType):
        (arg,) = [a for a in typing.get_args(tp) if a is not type(None)]
        return st.none() | for_type(arg)
    if origin is list:
        return st.lists(for_type(typing.get_args(tp)[0]), max_size=3)
    if origin is dict:
        return st.dictionaries(text, for_type(typing.get_args(tp)[1]), max_size=3)
    if origin is tuple:
        return st.tuples(*[finite for _ in typing.get_args(tp)])
    if isinstance(tp, type):
        if issubclass(tp, Enum):
            return st.sampled_from(list(tp))
        if dataclasses.is_dataclass(tp):
            return for_struct(tp)
        simple: dict[type, st.SearchStrategy[Any]] = {
            str: text,
            float: finite,
            int: st.integers(INT_MIN, INT_MAX),
            bool: st.booleans(),
            bytes: st.binary(max_size=24),
        }
        return simple[tp]
    raise TypeError(tp)


headers = st.builds(Header, stamp=finite, frame_id=text, source=text, seq=st.integers(INT_MIN, INT_MAX))


def _index_fields(hints: dict[str, Any]) -> list[tuple[str, str]]:
    out = []
    for name, tp in hints.items():
        if typing.get_origin(tp) is typing.Annotated:
            out += [(name, m.indexes) for m in typing.get_args(tp)[1:] if isinstance(m, ArraySpec) and m.indexes]
    return out


def for_struct(cls: type) -> st.SearchStrategy[Any]:
    hints = typing.get_type_hints(cls, include_extras=True)
    kwargs = {f.name: for_type(hints[f.name]) for f in dataclasses.fields(cls) if f.name != "header"}
    if issubclass(cls, Frame):
        kwargs["header"] = headers
    built = st.builds(cls, **kwargs)
    index = _index_fields(hints)
    if not index:
        return built

    def fix(obj: Any) -> Any:  # index arrays name rows of their sibling (a mesh's faces, its vertices)
        changes = {}
        for name, of in index:
            idx, rows = getattr(obj, name), len(getattr(obj, of))
            changes[name] = (idx % rows).astype(idx.dtype) if rows else idx[:0]
        return dataclasses.replace(obj, **changes)

    return built.map(fix)


# any msgpack-able value, hostile ones included: big and small ints, NaN, ext
# types, bytes and int map keys, deep nesting
_leaves = (
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=8)
    | st.binary(max_size=16)
    | st.builds(lambda c, d: __import__("msgpack").ExtType(c, d), st.integers(0, 127), st.binary(max_size=8))
)
anything = st.recursive(
    _leaves,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.text(max_size=6) | st.integers(-5, 5) | st.binary(max_size=4), inner, max_size=4)
    ),
    max_leaves=12,
)
