"""ROS message types as the reference rosbridge server knows them.

The definitions come from rosbags' type stores (ROS 1 Noetic, and the newest
ROS 2 release rosbags ships, ``Stores.LATEST``): std_msgs, geometry_msgs,
sensor_msgs, actionlib_msgs, nav_msgs, shape_msgs, tf2_msgs,
visualization_msgs and more; the workspace's own ``sarw_msgs`` are parsed
from their ``.msg`` / ``.srv`` text in ``protocols/ros/`` (the same files
app developers read).

A client is *bound* as ROS 1 (the default) or ROS 2. :meth:`Types.filler`
gives, for a type and a binding, the function that does what rosbridge's
``message_conversion.populate_instance`` does to what a client sends:

* every field of the type, in its order, missing ones filled with their
  defaults (0, ``false``, ``""``, ``[]``, fixed arrays of defaults, nested
  messages filled the same way, stamps zero);
* a field the type does not have, or a value of the wrong type (an integer
  out of its type's range, a float for an integer, a non-finite number, a
  string longer than its bound, a fixed array of the wrong length) is an
  error naming the field (:class:`FieldError`);
* ``pkg/Type`` and ``pkg/msg/Type`` name one type; time is taken as
  ``{secs, nsecs}`` or ``{sec, nanosec}`` and given in the binding's form;
  ``Header.seq`` exists for ROS 1 only; ``uint8[]`` and ``char[]`` (a base64
  string or a list of bytes) come out as base64, as the reference sends them.

A type only one store has (``actionlib_msgs`` is ROS 1's, ``tf2_msgs`` here
ROS 2's) is known to both bindings: its nested headers and stamps take the
binding's form. :meth:`Types.renderer` turns a filled message into another
binding's form (for a subscriber bound differently from the publisher); it
drops fields that binding's type does not have. Each (type, binding) compiles
once into straight-line Python (the hot path is a PoseStamped at hundreds of
Hz), like the protocol's own struct codecs.
"""

from __future__ import annotations

import base64
import binascii
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from sarw_edge.errors import GatewayError
from sarw_edge.gateway.ops import canonical_type, shown
from sarw_edge.gateway.rosmsg import TimeStyle

#: ``fill(msg, where="")`` -> the message filled and checked
Fill = Callable[..., dict[str, Any]]

#: the ``.msg`` / ``.srv`` files of the workspace's own types
SARW_MSGS = Path(__file__).resolve().parents[2] / "protocols" / "ros"

_INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "byte": (-(2**7), 2**7 - 1),  # ROS 1 byte is an int8 (deprecated alias)
    "char": (0, 2**8 - 1),  # ROS 1 char is a uint8
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
_FLOAT_MAX = {"float32": 3.4028234663852886e38, "float64": 1.7976931348623157e308}
_BYTES = ("uint8", "char", "byte", "octet")
_TIME = ("builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration")


class FieldError(GatewayError):
    """A message that does not fit its type: the field is named."""

    cause = "gateway:field_type"


def _fail(where: str, typ: str, expected: str, v: Any) -> FieldError:
    return FieldError(f"{typ}: field {where!r}: expected {expected}, got {shown(v)}", field=where)


def _unknown(v: dict[str, Any], keys: frozenset[str], where: str, typ: str) -> FieldError:
    extra = sorted(str(k) for k in v if k not in keys)
    at = f"{where}.{extra[0]}" if where else extra[0]
    return FieldError(
        f"{typ}: field {at!r}: not a field of {typ} (its fields: {', '.join(sorted(keys)) or 'none'})",
        field=at,
        cause="gateway:unknown_field",
    )


# --------------------------------------------------------------------------- leaves (called by generated code)


# The generated code checks the usual case inline and calls these for the
# rest (an int for a float, and every error); ``p`` + ``name`` is the field's
# path, joined only when it is needed.


def _float(v: Any, bound: float, p: str, name: str, typ: str) -> float:
    if (type(v) is float or type(v) is int) and -bound <= v <= bound:
        return float(v)
    raise _fail(p + name, typ, "a finite number", v)


def _int(v: Any, lo: int, hi: int, p: str, name: str, typ: str) -> int:
    if type(v) is int and lo <= v <= hi:
        return v
    raise _fail(p + name, typ, f"an integer in [{lo}, {hi}]", v)


def _bool(v: Any, p: str, name: str, typ: str) -> bool:
    if v is True or v is False:
        return bool(v)
    raise _fail(p + name, typ, "true or false", v)


def _str(v: Any, bound: int, p: str, name: str, typ: str) -> str:
    if type(v) is str and (not bound or len(v) <= bound):
        return v
    raise _fail(p + name, typ, f"a string of at most {bound} characters" if bound else "a string", v)


def _bytes(v: Any, n: int, fixed: bool, where: str, typ: str) -> str:
    """``uint8[]``: base64 text (as rosbridge sends it) from base64 or a list of bytes."""
    if type(v) is str:
        try:
            raw = base64.b64decode(v, validate=True)
        except (binascii.Error, ValueError):
            raise _fail(where, typ, "base64 text or a list of bytes", v) from None
    elif type(v) is list:
        try:
            raw = bytes(v)
        except (TypeError, ValueError):
            raise _fail(where, typ, "a list of integers in [0, 255]", v) from None
    else:
        raise _fail(where, typ, "base64 text or a list of bytes", v)
    if (fixed and len(raw) != n) or (not fixed and n and len(raw) > n):
        raise _fail(where, typ, f"{'exactly' if fixed else 'at most'} {n} bytes", f"{len(raw)} bytes")
    return v if type(v) is str else base64.b64encode(raw).decode("ascii")


def _list(v: Any, n: int, fixed: bool, where: str, typ: str) -> list[Any]:
    if type(v) is not list:
        raise _fail(where, typ, "a list", v)
    if (fixed and len(v) != n) or (not fixed and n and len(v) > n):
        raise _fail(where, typ, f"{'exactly' if fixed else 'at most'} {n} items", f"{len(v)} items")
    return v


def _time(v: Any, ros2: bool, duration: bool, strict: bool, p: str, name: str, typ: str) -> dict[str, int]:
    """A stamp from ``{secs, nsecs}`` or ``{sec, nanosec}``, in the binding's form."""
    where = p + name
    if type(v) is not dict:
        raise _fail(where, typ, "{secs, nsecs} or {sec, nanosec}", v)
    if "sec" in v or "nanosec" in v:
        s, ns = v.get("sec", 0), v.get("nanosec", 0)
        names = ("sec", "nanosec")
    else:
        s, ns = v.get("secs", 0), v.get("nsecs", 0)
        names = ("secs", "nsecs")
    if strict and any(k not in names for k in v):
        raise _unknown(v, frozenset(names), where, typ)
    lo, hi = (-(2**31), 2**31 - 1) if duration or ros2 else (0, 2**32 - 1)
    s = _int(s, lo, hi, where + ".", names[0], typ)
    ns = _int(ns, 0, 2**32 - 1, where + ".", names[1], typ)
    return {"sec": s, "nanosec": ns} if ros2 else {"secs": s, "nsecs": ns}


_ENV: dict[str, Any] = {
    "MAXF": _FLOAT_MAX["float64"],
    "_float": _float,
    "_int": _int,
    "_bool": _bool,
    "_str": _str,
    "_bytes": _bytes,
    "_list": _list,
    "_time": _time,
    "_fail": _fail,
    "_unknown": _unknown,
}

_EMPTY: dict[str, Any] = {}


# --------------------------------------------------------------------------- the registry


def _store_name(name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> the stores' ``pkg/msg/Type``."""
    c = canonical_type(name)
    pkg, _, rest = c.partition("/")
    return f"{pkg}/msg/{rest}" if rest and "/" not in rest else c


def _sarw_types() -> dict[str, Any]:
    """The workspace's own messages and services (``X.srv`` -> ``X_Request``, ``X_Response``)."""
    out: dict[str, Any] = {}
    if not SARW_MSGS.is_dir():
        return out
    for path in sorted(SARW_MSGS.glob("*/msg/*.msg")):
        out.update(get_types_from_msg(path.read_text(), f"{path.parts[-3]}/msg/{path.stem}"))
    for path in sorted(SARW_MSGS.glob("*/srv/*.srv")):
        req, _, resp = path.read_text().partition("\n---")
        pkg = path.parts[-3]
        out.update(get_types_from_msg(req, f"{pkg}/msg/{path.stem}_Request"))
        out.update(get_types_from_msg(resp, f"{pkg}/msg/{path.stem}_Response"))
    return out


class Types:
    """The message types of both bindings, compiled on first use."""

    def __init__(self, ros1: Typestore | None = None, ros2: Typestore | None = None) -> None:
        self.stores = {
            TimeStyle.ROS1: ros1 or get_typestore(Stores.ROS1_NOETIC),
            TimeStyle.ROS2: ros2 or get_typestore(Stores.LATEST),
        }
        own = _sarw_types()
        if own:
            for st in self.stores.values():
                st.register(own)
        self._fns: dict[tuple[str, TimeStyle, bool], Fill | None] = {}
        self._named: dict[tuple[str, TimeStyle, bool], Fill | None] = {}
        self._n = 0

    def _fields(self, name: str, binding: TimeStyle) -> list[tuple[str, Any]] | None:
        """The fields of ``name`` (store spelling) for ``binding``: its own
        store's definition, else the other's."""
        for b in (binding, TimeStyle.ROS2 if binding is TimeStyle.ROS1 else TimeStyle.ROS1):
            got = self.stores[b].fielddefs.get(name)
            if got is not None:
                return list(got[1])
        return None

    def known(self, type_name: str) -> bool:
        return bool(type_name) and self._fields(_store_name(type_name), TimeStyle.ROS1) is not None

    def filler(self, type_name: str, binding: TimeStyle) -> Fill | None:
        """Check and fill a client's message of ``type_name`` (``None``: a type nobody knows)."""
        k = (type_name, binding, True)
        try:
            return self._named[k]  # the hot path: one lookup by the name as the client spelled it
        except KeyError:
            return self._lookup(k)

    def renderer(self, type_name: str, binding: TimeStyle) -> Fill | None:
        """A filled message (of either binding) in ``binding``'s form."""
        k = (type_name, binding, False)
        try:
            return self._named[k]
        except KeyError:
            return self._lookup(k)

    def _lookup(self, k: tuple[str, TimeStyle, bool]) -> Fill | None:
        fn = self._fn(_store_name(k[0]), k[1], k[2]) if k[0] else None
        if len(self._named) < 10_000:  # clients may name any number of types
            self._named[k] = fn
        return fn

    def request_filler(self, srv_type: str, binding: TimeStyle) -> Fill | None:
        return self.filler(_store_name(srv_type).replace("/srv/", "/msg/") + "_Request", binding)

    def response_filler(self, srv_type: str, binding: TimeStyle) -> Fill | None:
        return self.filler(_store_name(srv_type).replace("/srv/", "/msg/") + "_Response", binding)

    # ------------------------------------------------------------------ compiling

    def _fn(self, name: str, binding: TimeStyle, strict: bool) -> Fill | None:
        k = (name, binding, strict)
        if k in self._fns:
            return self._fns[k]
        fields = self._fields(name, binding)
        if fields is None:
            self._fns[k] = None
            return None
        fn = self._compile(name, fields, binding, strict)
        self._fns[k] = fn
        return fn

    def _compile(self, name: str, fields: list[tuple[str, Any]], binding: TimeStyle, strict: bool) -> Fill:
        """Generated code for one (type, binding): ``f(v, w="")`` -> the filled
        dict. Nested messages are inlined (their checks as statements first,
        then one dict display), so a PoseStamped is one call."""
        self._n += 1
        fname = f"_fill_{self._n}"
        g = _Gen(self, binding, strict)
        fast = g.complete(fields, "v", 0) if strict else None
        body = g.message(name, fields, "v", "", 0)
        lines = [f"def {fname}(v, w=''):"]
        if fast is not None:
            # a message already complete and valid (what a ROS# app sends) is taken as it is
            lines.append(f"    if {fast}: return v")
        lines += ["    p = w + '.' if w else ''", *g.stmts, f"    return {body}"]
        code = "\n".join(lines)
        exec(compile(code, f"<rostypes {canonical_type(name)} {binding.value}>", "exec"), g.env)
        fn: Fill = g.env[fname]
        return fn

    def _element(self, node: Any, binding: TimeStyle, strict: bool, typ: str) -> Callable[[Any, str, int], Any]:
        """The filler of one array element: ``e(x, where_of_the_array, index)``."""
        kind, spec = node
        if int(kind) == 1:
            t, bound = spec
            if t in _FLOAT_MAX:
                top = _FLOAT_MAX[t]
                return lambda x, w, k: x if type(x) is float and -top <= x <= top else _float(x, top, w, f"[{k}]", typ)
            if t in _INT_RANGES:
                lo, hi = _INT_RANGES[t]
                return lambda x, w, k: x if type(x) is int and lo <= x <= hi else _int(x, lo, hi, w, f"[{k}]", typ)
            if t == "bool":
                return lambda x, w, k: _bool(x, w, f"[{k}]", typ)
            return lambda x, w, k: _str(x, bound, w, f"[{k}]", typ)
        if int(kind) == 2 and spec in _TIME:
            ros2, dur = binding is TimeStyle.ROS2, spec.endswith("Duration")
            return lambda x, w, k: _time(x, ros2, dur, strict, w, f"[{k}]", typ)
        if int(kind) == 2:
            sub = self._fn(spec, binding, strict)
            if sub is not None:
                return lambda x, w, k: sub(x, f"{w}[{k}]")
        return lambda x, w, k: x  # nested arrays do not occur in ROS; unknown types pass as they came


class _Gen:
    """Emits the code of one compiled filler (see :meth:`Types._compile`)."""

    def __init__(self, types: Types, binding: TimeStyle, strict: bool) -> None:
        self.types = types
        self.binding = binding
        self.strict = strict
        self.env: dict[str, Any] = {**_ENV, "EMPTY": _EMPTY}
        self.stmts: list[str] = []
        self.n = 0

    def const(self, value: Any) -> str:
        self.n += 1
        self.env[f"C{self.n}"] = value
        return f"C{self.n}"

    def message(self, name: str, fields: list[tuple[str, Any]], var: str, path: str, depth: int) -> str:
        """Statements checking ``var`` as a ``name`` at ``path`` (static, after
        the caller's ``w``), and the dict display of its filled fields."""
        typ = self.const(canonical_type(name))
        keys = self.const(frozenset(f for f, _ in fields))
        at = f"p + {path[:-1]!r}" if path else "w"
        self.stmts.append(f"    if type({var}) is not dict: raise _fail({at}, {typ}, 'an object', {var})")
        if self.strict:
            self.stmts.append(f"    if not {keys}.issuperset({var}): raise _unknown({var}, {keys}, {at}, {typ})")
        items = [f"{f!r}: {self.field(node, var, f, path, typ, depth)}" for f, node in fields]
        return "{" + ", ".join(items) + "}"

    def field(self, node: Any, var: str, f: str, path: str, typ: str, depth: int) -> str:
        kind, spec = node
        kn = int(kind)
        fld = repr(path + f)
        where = f"p + {fld}"
        if kn == 1:  # BASE
            t, bound = spec
            return self.leaf(t, bound, f"{var}.get({f!r}, {self.const(_default(t))})", fld, typ)
        val = f"{var}.get({f!r}, EMPTY)"
        if kn == 2:  # NAME: a stamp, or a nested message
            if spec in _TIME:
                ros2, dur = self.binding is TimeStyle.ROS2, spec.endswith("Duration")
                call = f"_time(t{self.n + 1}, {ros2}, {dur}, {self.strict}, p, {fld}, {typ})"
                self.n += 1
                t, a, b = f"t{self.n}", f"a{self.n}", f"b{self.n}"
                lo, hi = (-(2**31), 2**31 - 1) if dur or ros2 else (0, 2**32 - 1)
                s, ns = ("sec", "nanosec") if ros2 else ("secs", "nsecs")
                # the usual case inline: this binding's spelling, both fields, in range
                fast = (
                    f"type({t} := {val}) is dict and len({t}) == 2"
                    f" and type({a} := {t}.get({s!r})) is int and {lo} <= {a} <= {hi}"
                    f" and type({b} := {t}.get({ns!r})) is int and 0 <= {b} <= {2**32 - 1}"
                )
                return f"({{{s!r}: {a}, {ns!r}: {b}}} if {fast} else {call})"
            fields = self.types._fields(spec, self.binding)
            if fields is None:  # a type the stores lack: kept as it came
                return f"{var}.get({f!r})"
            if depth < 6:
                self.n += 1
                sub = f"v{self.n}"
                self.stmts.append(f"    {sub} = {val}")
                return self.message(spec, fields, sub, f"{path}{f}.", depth + 1)
            fn = self.types._fn(spec, self.binding, self.strict)
            return f"{self.const(fn)}({val}, {where})"
        # ARRAY (3, fixed) or SEQUENCE (4, bounded if n > 0)
        (ekind, espec), n = spec
        fixed = kn == 3
        if int(ekind) == 1 and espec[0] in _BYTES:
            dflt = self.const(base64.b64encode(bytes(n)).decode() if fixed else "")
            return f"_bytes({var}.get({f!r}, {dflt}), {n}, {fixed}, {where}, {typ})"
        elem = self.const(self.types._element((ekind, espec), self.binding, self.strict, self.env[typ]))
        dflt = self.const(([_default(espec[0])] * n if int(ekind) == 1 else [_EMPTY] * n) if fixed else [])
        lst = f"_list({var}.get({f!r}, {dflt}), {n}, {fixed}, {where}, {typ})"
        return f"[{elem}(x, {where}, k) for k, x in enumerate({lst})]"

    def complete(self, fields: list[tuple[str, Any]], var: str, depth: int) -> str | None:
        """A test that ``var`` already is the filled message: every field there
        (and no other: the count matches), every value of its exact type and in
        range, stamps in this binding's spelling; ``None`` for types with
        arrays (their elements are filled one by one anyway)."""
        parts = [f"type({var}) is dict", f"len({var}) == {len(fields)}"]
        for f, (kind, spec) in fields:
            kn = int(kind)
            self.n += 1
            x = f"q{self.n}"
            got = f"({x} := {var}.get({f!r}))"
            if kn == 1:
                t, bound = spec
                if t == "float64":
                    parts.append(f"type{got} is float and {x} - {x} == 0.0")
                elif t in _FLOAT_MAX:
                    parts.append(f"type{got} is float and -{_FLOAT_MAX[t]!r} <= {x} <= {_FLOAT_MAX[t]!r}")
                elif t in _INT_RANGES:
                    lo, hi = _INT_RANGES[t]
                    parts.append(f"type{got} is int and {lo} <= {x} <= {hi}")
                elif t == "bool":
                    parts.append(f"({got} is True or {x} is False)")
                else:
                    parts.append(f"type{got} is str" + (f" and len({x}) <= {bound}" if bound else ""))
            elif kn == 2 and spec in _TIME:
                ros2, dur = self.binding is TimeStyle.ROS2, spec.endswith("Duration")
                lo, hi = (-(2**31), 2**31 - 1) if dur or ros2 else (0, 2**32 - 1)
                sname, nsname = ("sec", "nanosec") if ros2 else ("secs", "nsecs")
                parts.append(
                    f"type{got} is dict and len({x}) == 2 and type({x}.get({sname!r})) is int"
                    f" and {lo} <= {x}[{sname!r}] <= {hi} and type({x}.get({nsname!r})) is int"
                    f" and 0 <= {x}[{nsname!r}] <= {2**32 - 1}"
                )
            elif kn == 2 and depth < 6:
                sub = self.types._fields(spec, self.binding)
                inner = self.complete(sub, x, depth + 1) if sub is not None else None
                if inner is None:
                    return None
                parts.append(f"({got} is not None and {inner})")
            else:
                return None
        return " and ".join(parts)

    def leaf(self, t: str, bound: int, val: str, fld: str, typ: str) -> str:
        """A primitive field: the usual case inline (a walrus keeps the value), the rest a call."""
        self.n += 1
        x = f"x{self.n}"
        if t == "float64":  # x - x == 0 is false for NaN and infinities
            return f"({x} if type({x} := {val}) is float and {x} - {x} == 0.0 else _float({x}, MAXF, p, {fld}, {typ}))"
        if t in _FLOAT_MAX:
            b = repr(_FLOAT_MAX[t])
            return f"({x} if type({x} := {val}) is float and -{b} <= {x} <= {b} else _float({x}, {b}, p, {fld}, {typ}))"
        if t in _INT_RANGES:
            lo, hi = _INT_RANGES[t]
            return f"({x} if type({x} := {val}) is int and {lo} <= {x} <= {hi} else _int({x}, {lo}, {hi}, p, {fld}, {typ}))"
        if t == "bool":
            return f"({x} if ({x} := {val}) is True or {x} is False else _bool({x}, p, {fld}, {typ}))"
        if bound:
            return (
                f"({x} if type({x} := {val}) is str and len({x}) <= {bound} else _str({x}, {bound}, p, {fld}, {typ}))"
            )
        return f"({x} if type({x} := {val}) is str else _str({x}, 0, p, {fld}, {typ}))"


def _default(t: str) -> Any:
    if t in _FLOAT_MAX:
        return 0.0
    if t in _INT_RANGES:
        return 0
    if t == "bool":
        return False
    return ""


_TYPES: Types | None = None


def types() -> Types:
    """The process's registry (the stores load once, in about 0.3 s)."""
    global _TYPES
    if _TYPES is None:
        _TYPES = Types()
    return _TYPES


__all__ = ["FieldError", "Fill", "Types", "types"]
