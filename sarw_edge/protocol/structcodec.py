"""Compiled codecs of whole dataclasses: structs and frames.

:func:`struct_codec` compiles a dataclass's codec from its field annotations
(:mod:`sarw_edge.protocol.types`, built from the leaf codecs of
:mod:`sarw_edge.protocol.fieldcodec`) and caches it; :func:`codec_for` gives the
codec of one field type.

How it is fast (the pose round trip must beat plain ``json``): each struct's
decoder and encoder is generated Python source, one straight-line statement per
field with the common case checked inline (``fieldcodec.INLINE``), and each
frame class gets one decoder for the whole frame, header included. Field paths
for errors are built only when an error travels up: a struct that sees a
``ValidationError`` re-runs its fields one by one (:func:`fields_of`) to find
the failing one and prefixes its name, so a valid frame pays nothing for them.
Decoded structs are made without the dataclass ``__init__`` (frozen dataclasses
assign each field through ``object.__setattr__``, which costs more than all the
checks); classes with ``__post_init__`` or ``__slots__`` go through it.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any, cast

from sarw_edge.errors import ValidationError
from sarw_edge.protocol.fieldcodec import (
    INLINE,
    INT_MAX,
    INT_MIN,
    MISSING,
    QUAT_EXACT,
    QUAT_INLINE,
    VEC3_DECODERS,
    Decoder,
    Encoder,
    Limits,
    array_decoder,
    array_encoder,
    bad,
    bounded_decoder,
    dec_bool,
    dec_bytes,
    dec_float,
    dec_int,
    dec_str,
    dict_decoder,
    dict_encoder,
    enc_bool,
    enc_bytes,
    enc_float,
    enc_floats,
    enc_int,
    enum_codec,
    floats_decoder,
    list_decoder,
    list_encoder,
    optional,
    quat_decoder,
    within,
)
from sarw_edge.protocol.frames import Frame, Header
from sarw_edge.protocol.types import ArraySpec, Bound, QuatSpec

# --------------------------------------------------------------------------- structs


@dataclass
class _Field:
    name: str
    dec: Decoder
    enc: Encoder | None  # None: the value is already plain (str)
    required: bool
    default: Any
    factory: Callable[[], Any] | None


Plan = list[tuple[str, Decoder, bool, Any, "Callable[[], Any] | None"]]
Builder = Callable[[Any, Limits, dict[str, Any]], Any]
#: (frame map, its header map, limits, the slow path (map, limits) -> frame) -> frame
FrameDecoder = Callable[[Any, dict[str, Any], Limits, Callable[[Any, Limits], Any]], Any]


@dataclass
class Struct:
    """The compiled codec of one dataclass.

    ``dec(v, lim)`` checks ``v`` is a map and builds the instance; ``build(v,
    lim, first)`` builds it from a map known to be one, with the fields in
    ``first`` set as given (a frame's header); ``make(fields)`` builds it from
    decoded values; ``enc(obj, mode)`` gives its plain map; ``frame(v, h, lim,
    slow)`` (frame classes) decodes a whole frame whose header map is ``h``.
    """

    cls: type
    fields: list[_Field]
    dec: Decoder
    enc: Encoder
    build: Builder
    make: Callable[[dict[str, Any]], Any]
    frame: FrameDecoder | None = None  # frame classes: the whole frame, header included


STRUCTS: dict[type, Struct] = {}


def struct_codec(cls: type) -> Struct:
    """The codec of dataclass ``cls`` (a frame's header field is left out)."""
    st = STRUCTS.get(cls)
    if st is None:
        st = _compile(cls)
    return st


def _compile(cls: type) -> Struct:
    # Register a lazy placeholder first so that a self-referencing type resolves.
    st = Struct(
        cls,
        [],
        lambda v, lim: STRUCTS[cls].dec(v, lim),
        lambda v, m: STRUCTS[cls].enc(v, m),
        lambda v, lim, first: STRUCTS[cls].build(v, lim, first),
        lambda d: STRUCTS[cls].make(d),
    )
    STRUCTS[cls] = st
    try:
        hints = typing.get_type_hints(cls, include_extras=True)
        fields = []
        for f in dataclasses.fields(cls):
            if f.name == "header" and issubclass(cls, Frame):
                continue
            dec, enc = codec_for(hints[f.name], f"{cls.__name__}.{f.name}")
            required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
            factory = None if f.default_factory is dataclasses.MISSING else f.default_factory
            default = None if f.default is dataclasses.MISSING else f.default
            fields.append(_Field(f.name, dec, enc, required, default, factory))
    except Exception:
        del STRUCTS[cls]
        raise
    make = _maker(cls)
    build, dec, frame = _gen_decoders(cls, fields, make)
    check = _index_check(cls, hints)
    if check is not None:
        build, dec, frame = _checked(build, check), _checked(dec, check), _checked(frame, check) if frame else None
    STRUCTS[cls] = Struct(cls, fields, dec, _gen_encoder(cls, fields), build, make, frame)
    return STRUCTS[cls]


def _index_check(cls: type, hints: dict[str, Any]) -> Callable[[Any], None] | None:
    """The check of the integer arrays of ``cls`` that index a sibling's rows
    (:attr:`ArraySpec.indexes`), or None when it has none."""
    pairs = []
    for name, tp in hints.items():
        if typing.get_origin(tp) is typing.Annotated:
            for m in typing.get_args(tp)[1:]:
                if isinstance(m, ArraySpec) and m.indexes is not None:
                    pairs.append((name, m.indexes))
    if not pairs:
        return None

    def check(obj: Any) -> None:
        for name, of in pairs:
            idx, rows = getattr(obj, name), len(getattr(obj, of))
            if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= rows):
                raise ValidationError(
                    name,
                    f"indices of {of!r} in [0, {rows})",
                    f"indices in [{int(idx.min())}, {int(idx.max())}]",
                    cause=f"range:{name}",
                )

    return check


def _checked(fn: Any, check: Callable[[Any], None]) -> Any:
    def run(*args: Any) -> Any:
        obj = fn(*args)
        check(obj)
        return obj

    return run


def _maker(cls: type) -> Callable[[dict[str, Any]], Any]:
    """Build an instance from validated field values without ``__init__``."""
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        return lambda d: cls(**d)
    new = object.__new__
    setattr_ = object.__setattr__

    def make(d: dict[str, Any]) -> Any:
        obj: Any = new(cls)
        setattr_(obj, "__dict__", d)
        return obj

    return make


def fields_of(plan: Plan, v: dict[Any, Any], lim: Limits, out: dict[str, Any]) -> dict[str, Any]:
    """The slow, plain decoder of a struct's fields: one at a time, naming the
    field of any error. Generated decoders fall back to it to name an error."""
    name = ""
    try:
        for name, dec, required, default, factory in plan:
            x = v.get(name, MISSING)
            if x is not MISSING:
                out[name] = dec(x, lim)
            elif required:
                raise ValidationError("", "a value (required field)", "nothing", cause="missing:")
            else:
                out[name] = default if factory is None else factory()
    except ValidationError as err:
        raise within(err, name) from None
    return out


def _slow_field(f: _Field) -> Decoder:
    """The field's full decoder, with its default when absent."""
    dec, required, default, factory = f.dec, f.required, f.default, f.factory

    def slow(x: Any, lim: Limits) -> Any:
        if x is MISSING:
            if required:
                raise ValidationError("", "a value (required field)", "nothing", cause="missing:")
            return default if factory is None else factory()
        return dec(x, lim)

    return slow


def _gen_decoders(
    cls: type, fields: list[_Field], make: Callable[[dict[str, Any]], Any]
) -> tuple[Builder, Decoder, FrameDecoder | None]:
    plan: Plan = [(f.name, f.dec, f.required, f.default, f.factory) for f in fields]
    make_direct = not (hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"))
    ns: dict[str, Any] = {
        "new": object.__new__,
        "cls": cls,
        "M": MISSING,
        "VE": ValidationError,
        "INT_MIN": INT_MIN,
        "INT_MAX": INT_MAX,
        "QUAT_EXACT": QUAT_EXACT,
        "fields_of": fields_of,
        "plan": plan,
        "make": make,
        "bad": bad,
    }
    body = []
    for i, f in enumerate(fields):
        ns[f"d{i}"] = f.dec
        ns[f"s{i}"] = _slow_field(f)
        q = repr(f.name)
        body.append(f"        x = g({q}, M)")
        inline = INLINE.get(f.dec)
        if inline is not None:
            body.append(f"        o[{q}] = x if {inline} else s{i}(x, lim)")
        else:
            body.append(f"        o[{q}] = d{i}(x, lim) if x is not M else s{i}(x, lim)")
    if not body:
        body.append("        pass")
    catch = ["    except VE:", "        fields_of(plan, v, lim, {})", "        raise"]
    if make_direct:  # fill the new instance's own __dict__
        new = ["    obj = new(cls)", "    o = obj.__dict__"]
        done = "    return obj"
    else:
        new = ["    o = {}"]
        done = "    return make(o)"
    build = ["def build(v, lim, first):", *new, "    o.update(first)", "    g = v.get", "    try:", *body, *catch, done]
    dec = ["def dec(v, lim):", "    if type(v) is not dict:", "        raise bad('a map', v)", *new]
    dec += ["    g = v.get", "    try:", *body, *catch, done]
    frame = _gen_frame_prologue(cls, ns) if make_direct and issubclass(cls, Frame) else []
    if frame:
        frame += [*new, "    o['header'] = hdr", "    g = v.get", "    try:", *body, *catch, done]
    src = "\n".join([*build, "", *dec, "", *frame, ""])
    exec(compile(src, f"<sarw codec {cls.__qualname__}>", "exec"), ns)
    return ns["build"], ns["dec"], ns.get("frame")


def _gen_frame_prologue(cls: type[Frame], ns: dict[str, Any]) -> list[str]:
    """The start of ``frame(v, h, lim, slow)``: the whole frame's decoder given its
    header map ``h`` (schema already looked up). The common case (this major,
    plain header values) is checked inline; anything else goes to
    ``slow(v, lim)``, the step-by-step decoder that converts or names the error."""
    ns["MAJOR"] = cls.VERSION[0]
    ns["Header"] = Header
    lines = [
        "def frame(v, h, lim, slow):",
        "    ver = h.get('version')",
        "    if not ((type(ver) is tuple or type(ver) is list) and len(ver) == 2 and type(ver[0]) is int"
        " and type(ver[1]) is int and ver[0] == MAJOR):",
        "        return slow(v, lim)",
        "    hdr = new(Header)",
        "    ho = hdr.__dict__",
    ]
    for i, f in enumerate(struct_codec(Header).fields):
        inline = INLINE.get(f.dec)
        if inline is None or f.required:
            return []  # a header field without a fast check: frames take the slow path only
        ns[f"hdefault{i}"] = f.default if f.factory is None else f.factory
        default = f"hdefault{i}" if f.factory is None else f"hdefault{i}()"
        lines += [f"    x = h.get({f.name!r}, M)", "    if x is M:", f"        x = {default}"]
        lines += [f"    elif not ({inline}):", "        return slow(v, lim)", f"    ho[{f.name!r}] = x"]
    return lines


def _gen_encoder(cls: type, fields: list[_Field]) -> Encoder:
    """For a frame class the map starts with its ``header`` (schema and version
    are the class's constants)."""
    ns: dict[str, Any] = {}
    slots = hasattr(cls, "__slots__")
    items = []
    if issubclass(cls, Frame):
        ns["SCHEMA"] = cls.SCHEMA
        ns["MAJOR"], ns["MINOR"] = cls.VERSION
        items.append(
            "'header': {'schema': SCHEMA, 'version': [MAJOR, MINOR],"
            " 'stamp': (s if type(s := (h := v.header).stamp) is float else float(s)),"
            " 'frame_id': h.frame_id, 'source': h.source, 'seq': (q if type(q := h.seq) is int else int(q))}"
        )
    for i, f in enumerate(fields):
        get = f"v.{f.name}" if slots else f"d[{f.name!r}]"
        n = 3 if f.dec in VEC3_DECODERS else 4 if INLINE.get(f.dec) is QUAT_INLINE else 0
        if f.enc is None:
            items.append(f"{f.name!r}: {get}")
        elif f.enc is enc_float:
            items.append(f"{f.name!r}: (x if type(x := {get}) is float else float(x))")
        elif f.enc is enc_floats and n:  # a tuple of Python floats is already plain
            ns[f"e{i}"] = f.enc
            check = " and ".join(f"type(x[{k}]) is float" for k in range(n))
            items.append(f"{f.name!r}: (x if type(x := {get}) is tuple and len(x) == {n} and {check} else e{i}(x, m))")
        else:
            ns[f"e{i}"] = f.enc
            items.append(f"{f.name!r}: e{i}({get}, m)")
    src = "def enc(v, m):\n" + ("" if slots else "    d = v.__dict__\n") + "    return {" + ", ".join(items) + "}\n"
    exec(compile(src, f"<sarw codec {cls.__qualname__}>", "exec"), ns)
    return cast(Encoder, ns["enc"])


def codec_for(tp: Any, where: str) -> tuple[Decoder, Encoder | None]:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        base, *meta = typing.get_args(tp)
        bounds = [m for m in meta if isinstance(m, Bound)]
        got: tuple[Decoder, Encoder | None] | None = None
        for m in meta:
            if isinstance(m, ArraySpec):
                got = array_decoder(m), array_encoder(m)
            elif isinstance(m, QuatSpec):
                got = quat_decoder(m), enc_floats
            elif m == "vec3":
                got = floats_decoder(3), enc_floats
            if got is not None:
                break
        if got is None:
            got = codec_for(base, where)
        for b in bounds:
            got = bounded_decoder(got[0], b), got[1]
        return got
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) != 1:
            raise TypeError(f"{where}: only Optional[T] unions are supported")
        return optional(*codec_for(args[0], where))
    if origin is list:
        (item,) = typing.get_args(tp)
        d, e = codec_for(item, where)
        return list_decoder(d), list_encoder(e)
    if origin is dict:
        k, item = typing.get_args(tp)
        if k is not str:
            raise TypeError(f"{where}: dict keys must be str")
        d, e = codec_for(item, where)
        return dict_decoder(d), dict_encoder(e)
    if origin is tuple:
        targs = typing.get_args(tp)
        if targs and all(a is float for a in targs):
            return floats_decoder(len(targs)), enc_floats
        raise TypeError(f"{where}: only tuples of floats are supported")
    if isinstance(tp, type):
        if issubclass(tp, Enum):
            return enum_codec(tp)
        if dataclasses.is_dataclass(tp):
            st = struct_codec(tp)  # a struct still compiling (recursive type) hands out its lazy codec
            return st.dec, st.enc
        simple: dict[type, tuple[Decoder, Encoder | None]] = {
            float: (dec_float, enc_float),
            int: (dec_int, enc_int),
            bool: (dec_bool, enc_bool),
            str: (dec_str, None),
            bytes: (dec_bytes, enc_bytes),
        }
        if tp in simple:
            return simple[tp]
    raise TypeError(f"{where}: unsupported field type {tp!r}")
