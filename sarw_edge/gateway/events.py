"""What the rosbridge hub reports to the rest of the gateway (sans I/O):
how it treats a topic (:class:`TopicRule`) and the :data:`Event` values of
:meth:`sarw_edge.gateway.hub.Hub.take_events`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, assert_never

from sarw_edge.errors import SarwError
from sarw_edge.gateway.rosmsg import TimeStyle


@dataclass(frozen=True)
class TopicRule:
    """How the hub treats a client's publication on a topic.

    ``relay_local``: deliver it to this gateway's subscribers (as a rosbridge
    server would). ``external``: report it as :class:`ClientPublished` (the
    gateway maps it to the workspace or passes it through zenoh).
    """

    relay_local: bool = True
    external: bool = True
    #: the human whose mapped topic this is ("" for unmapped topics)
    human: str = ""
    #: the types a mapped topic takes (canonical ``pkg/Type``; none: any)
    types: tuple[str, ...] = ()
    #: the type of a publication that names none (a mapped topic's own)
    type: str = ""
    #: never dropped on its way to the node's thread (a hologram's move or release)
    urgent: bool = False


PASS_THROUGH = TopicRule()


# --------------------------------------------------------------------------- events


@dataclass(frozen=True)
class ClientPublished:
    """A client's publication; ``msg`` (and ``msg_json``) filled and checked
    against ``type`` when ``known``, in ``binding``'s form."""

    client: int
    topic: str
    type: str
    msg: dict[str, Any]
    msg_json: str
    binding: TimeStyle = TimeStyle.ROS1
    known: bool = False
    #: the topic's rule is ``urgent``
    urgent: bool = False


@dataclass(frozen=True)
class ClientSubscribed:
    client: int
    topic: str
    type: str


@dataclass(frozen=True)
class ServiceRequested:
    """A call of a service no client advertised but the workspace offers;
    answer with :meth:`Hub.reply_service`."""

    call_id: int
    client: int
    service: str
    args: Any
    #: the humans the connection's token speaks for (None: any of the gateway's)
    humans: frozenset[str] | None = None


@dataclass(frozen=True)
class RemoteServiceRequested:
    """A call of a service no client here advertised and the gateway does not
    answer itself: ask the other gateways; answer with :meth:`Hub.reply_service`.
    ``timeout`` is the call's own (0: none given)."""

    call_id: int
    client: int
    service: str
    args: Any
    timeout: float


@dataclass(frozen=True)
class ServiceAdvertised:
    """A client here advertised ``service`` (the gateway offers it on zenoh)."""

    client: int
    service: str
    type: str


@dataclass(frozen=True)
class ServiceUnadvertised:
    """No client here provides ``service`` any more."""

    service: str


@dataclass(frozen=True)
class RemoteServiceAnswered:
    """The answer to :meth:`Hub.call_from_remote` number ``remote_id``: the
    provider's ``service_response``, or ``ok`` false with the reason
    (unadvertised, disconnected, timed out, no such service)."""

    remote_id: int
    service: str
    ok: bool
    values: Any


@dataclass(frozen=True)
class ClientError:
    client: int
    error: SarwError


@dataclass(frozen=True)
class ClientClosed:
    client: int


Event = (
    ClientPublished
    | ClientSubscribed
    | ServiceRequested
    | RemoteServiceRequested
    | ServiceAdvertised
    | ServiceUnadvertised
    | RemoteServiceAnswered
    | ClientError
    | ClientClosed
)


def client_of(ev: Event) -> int | None:
    """The client an event is about (``None``: about a service, not a client)."""
    match ev:
        case ServiceUnadvertised() | RemoteServiceAnswered():
            return None
        case (
            ClientPublished()
            | ClientSubscribed()
            | ServiceRequested()
            | RemoteServiceRequested()
            | ServiceAdvertised()
            | ClientError()
            | ClientClosed()
        ):
            return ev.client
        case _:
            assert_never(ev)
