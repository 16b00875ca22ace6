"""The one exception tree of sarw-edge.

::

    SarwError
    ├── ProtocolError            anything wrong with a frame or a key
    │   ├── DecodeError          bytes that are not a frame (msgpack, JSON, structure)
    │   ├── ValidationError      a frame whose field has the wrong type, value or size
    │   ├── VersionError         an unknown schema or major version
    │   └── KeyExprError         a key expression that does not parse, or disagrees with its frame
    ├── ConfigError              a device file or a parameter that is wrong
    ├── SecurityError            a certificate, key or access policy that is missing or wrong
    ├── BusError                 the transport failed (session, query timeout)
    ├── GeometryError            degenerate geometry (coincident eyes, zero quaternion)
    │   └── TransformError       frames not connected, time out of the buffer's range
    ├── ModelError               a hologram model that cannot be loaded or is too large
    ├── CoordinatorError         a request the coordinator cannot take
    ├── GatewayError             a rosbridge message the gateway cannot take
    ├── PlanningError            no path, no reachable goal
    ├── BridgeError              a ROS 2 message the ros2-bridge refuses (or ROS 2 not installed)
    ├── RecordingError           an MCAP recording that cannot be written or read (file, offset)
    └── FatalError               a node's own state can no longer be trusted: it stops

A node survives every other error (:mod:`sarw_edge.node.base`): a
``SarwError`` raised while it handles input is a rejection of that input,
counted per cause; any other exception is a bug, logged with its traceback and
counted, and the node goes on. Only a ``FatalError`` (or running out of
memory) ends the node's process, with a message saying why.

Every error names the field (or key, or file and line), what was expected and
what came. Foreign exceptions are translated at the boundary with ``raise ...
from err``.
"""

from __future__ import annotations


class SarwError(Exception):
    """Root of every error sarw-edge raises on purpose."""

    #: short, stable name of the cause, used to count rejections per cause
    cause: str = "error"

    def __init__(self, message: str, *, field: str | None = None, cause: str | None = None) -> None:
        super().__init__(message)
        self.field = field
        if cause is not None:
            self.cause = cause

    @property
    def message(self) -> str:
        return str(self.args[0]) if self.args else ""


class ProtocolError(SarwError):
    cause = "protocol"


class DecodeError(ProtocolError):
    cause = "decode"


class ValidationError(ProtocolError):
    cause = "validation"

    def __init__(
        self,
        field: str,
        expected: str,
        actual: object,
        *,
        cause: str | None = None,
    ) -> None:
        shown = actual if isinstance(actual, str) else repr(actual)
        if len(shown) > 120:
            shown = shown[:117] + "..."
        super().__init__(
            f"field {field!r}: expected {expected}, got {shown}",
            field=field,
            cause=cause or f"invalid:{field}",
        )
        self.expected = expected
        self.actual = actual


class VersionError(ProtocolError):
    cause = "version"


class KeyExprError(ProtocolError):
    cause = "key"


class ConfigError(SarwError):
    cause = "config"


class SecurityError(SarwError):
    cause = "security"


class BusError(SarwError):
    cause = "bus"


class GeometryError(SarwError):
    cause = "geometry"


class TransformError(GeometryError):
    cause = "transform"


class ModelError(SarwError):
    cause = "model"


class CoordinatorError(SarwError):
    cause = "coordinator"


class GatewayError(SarwError):
    cause = "gateway"


class PlanningError(SarwError):
    cause = "planning"


class BridgeError(SarwError):
    """A ROS 2 message the bridge cannot take: names the message field, what
    was expected and what came; ``cause`` is counted per cause."""

    cause = "ros2"

    def __init__(self, field: str, expected: str, actual: object, *, cause: str | None = None) -> None:
        shown = actual if isinstance(actual, str) else repr(actual)
        if len(shown) > 120:
            shown = shown[:117] + "..."
        super().__init__(f"field {field!r}: expected {expected}, got {shown}", field=field, cause=cause or field)
        self.expected = expected
        self.actual = actual


class RecordingError(SarwError):
    """A recording that cannot be written (the disk refused bytes) or read
    (truncated, corrupted): names the file and the byte ``offset``."""

    cause = "recording"

    def __init__(
        self, message: str, *, field: str | None = None, cause: str | None = None, offset: int | None = None
    ) -> None:
        super().__init__(message, field=field, cause=cause)
        self.offset = offset


class FatalError(SarwError):
    """The node's state is corrupt or cannot be kept (a journal that cannot be
    written, a broken invariant): going on could do or acknowledge the wrong
    thing, so the node stops and its supervisor restarts it."""

    cause = "fatal"
