"""The gateway's HTTP side, sans I/O: what a plain HTTP request on the
rosbridge port is answered with.

======================================  ======================================
request                                 answer
======================================  ======================================
``GET /``                               the headset app's ``index.html``
``GET /app/<path>``                     the app's static files
``GET /app/config.json``                the app's settings (JSON, see
                                        :meth:`Site.config`)
``GET /models/<sha256>.glb``            a model of the coordinator's store, as
                                        GLB (:class:`NeedModel`: the adapter
                                        fetches it, then :meth:`Site.model`)
``GET /room.glb``                       the room's mesh in ``map`` (ROS axes),
                                        where the gateway has one
                                        (:class:`Room`)
======================================  ======================================

``HEAD`` is answered as ``GET`` without the body; other methods get 405.
The app's files are read through a :data:`FileReader` (the package's
``sarw_edge/data/headset_app/`` or a folder of the device file's): a path
with ``..``, ``.``, an empty or hidden segment, a backslash or a NUL is 404
before any file is looked at. The app's own files carry ``Cache-Control:
no-cache`` and an ``ETag`` of their content (a reload revalidates, 304
when unchanged); a model is named by its hash, so its ``ETag`` is the hash
and it is cached for a year (``immutable``), 304 on a matching
``If-None-Match`` without asking the bus.

Where the gateway has tokens, ``config.json``, ``models/`` and ``room.glb`` need one (the
URL's ``?token=`` or ``Authorization: Bearer``, as the WebSocket): without
it 401. ``/`` and the static files are open, so the page can ask for a
token. Each answer says how its token check went (:class:`Auth`), for the
adapter's throttle (:mod:`sarw_edge.gateway.throttle`).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import mimetypes
import re
import urllib.parse
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from importlib import resources
from pathlib import Path
from typing import Any

#: the app's folder in the package (package data)
APP_PACKAGE_DIR = "data/headset_app"

#: reads an app file by its checked relative path (``"index.html"``,
#: ``"js/main.js"``); ``None`` when there is no such file
FileReader = Callable[[str], bytes | None]

_HASH = re.compile(r"^[0-9a-f]{64}$")
_MODEL = re.compile(r"^/models/([^/]*)\.glb$")

#: content types of the files a web app is made of (others: ``mimetypes``)
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".htm": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
    ".map": "application/json",
    ".webmanifest": "application/manifest+json",
    ".svg": "image/svg+xml",
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
    ".gif": "image/gif",
    ".webp": "image/webp",
    ".ico": "image/x-icon",
    ".wasm": "application/wasm",
    ".glb": "model/gltf-binary",
    ".gltf": "model/gltf+json",
    ".txt": "text/plain; charset=utf-8",
    ".woff": "font/woff",
    ".woff2": "font/woff2",
}
GLB_TYPE = "model/gltf-binary"
MODEL_CACHE_CONTROL = "public, max-age=31536000, immutable"


class Auth(Enum):
    """How a request's token check went."""

    #: nothing asked (an open path, or a gateway without tokens)
    OPEN = "open"
    OK = "ok"
    FAILED = "failed"


@dataclass(frozen=True)
class HttpRequest:
    """What routing reads of a request: method, target (path and query) and
    the two headers that matter."""

    method: str
    target: str
    authorization: str | None = None
    if_none_match: str | None = None

    @property
    def path(self) -> str:
        return self.target.split("?", 1)[0]

    @property
    def query(self) -> dict[str, list[str]]:
        q = self.target.split("?", 1)[1] if "?" in self.target else ""
        return urllib.parse.parse_qs(q)


@dataclass(frozen=True)
class Answer:
    """A complete HTTP answer. ``headers`` include ``Content-Length`` (of the
    body ``GET`` would carry: a ``HEAD`` answer's ``body`` is empty)."""

    status: int
    headers: tuple[tuple[str, str], ...]
    body: bytes = b""
    auth: Auth = Auth.OPEN


@dataclass(frozen=True)
class NeedModel:
    """The answer needs the model ``model_hash`` from the bus: fetch it, then
    :meth:`Site.model` (or :meth:`Site.model_timeout`)."""

    model_hash: str
    head: bool
    auth: Auth = Auth.OPEN


def matching_token(target: str, authorization: str | None, tokens: tuple[str, ...]) -> str | None:
    """The one of ``tokens`` that the URL query's ``token`` or a Bearer header
    holds (compared in constant time), or ``None``."""
    given: list[str] = urllib.parse.parse_qs(urllib.parse.urlsplit(target).query).get("token", [])
    if authorization and authorization.lower().startswith("bearer "):
        given.append(authorization[7:].strip())
    found = None
    for t in tokens:
        for g in given:
            if hmac.compare_digest(g.encode(), t.encode()):
                found = t
    return found


def _text(status: int, text: str, head: bool, auth: Auth = Auth.OPEN, *extra: tuple[str, str]) -> Answer:
    body = text.encode()
    headers = (
        ("Content-Type", "text/plain; charset=utf-8"),
        ("Content-Length", str(len(body))),
        ("Cache-Control", "no-store"),
        *extra,
    )
    return Answer(status, headers, b"" if head else body, auth)


def _etag_matches(if_none_match: str | None, etag: str) -> bool:
    """Whether ``If-None-Match`` names ``etag`` (weak tags compare equal, ``*`` matches)."""
    if not if_none_match:
        return False
    for tag in if_none_match.split(","):
        t = tag.strip()
        if t == "*" or t.removeprefix("W/") == etag:
            return True
    return False


def content_type(name: str) -> str:
    suffix = Path(name).suffix.lower()
    known = CONTENT_TYPES.get(suffix)
    if known is not None:
        return known
    guessed, _ = mimetypes.guess_type(name)
    return guessed or "application/octet-stream"


def safe_relative(path: str) -> str | None:
    """``path`` (URL-encoded, relative to the app folder) as a relative POSIX
    path, or ``None`` when it could leave the folder or names something
    hidden: ``..``, ``.``, empty or dot-first segments, backslashes, NULs,
    drive letters."""
    try:
        raw = urllib.parse.unquote(path, errors="strict")
    except UnicodeDecodeError:
        return None
    if not raw or "\\" in raw or "\x00" in raw or raw.startswith("/"):
        return None
    parts = raw.split("/")
    if any(not p or p.startswith(".") or ":" in p for p in parts):
        return None
    return "/".join(parts)


def folder_reader(root: Path) -> FileReader:
    """A :data:`FileReader` of the files under ``root`` (the resolved file
    must lie inside ``root``: a link out of it is no file)."""
    base = root.resolve()

    def read(rel: str) -> bytes | None:
        p = (base / rel).resolve()
        if not p.is_relative_to(base) or not p.is_file():
            return None
        try:
            return p.read_bytes()
        except OSError:
            return None

    return read


def package_reader() -> FileReader:
    """A :data:`FileReader` of the app shipped in the package
    (``sarw_edge/data/headset_app/``)."""
    root = resources.files("sarw_edge").joinpath(APP_PACKAGE_DIR)
    if isinstance(root, Path):
        return folder_reader(root)

    def read(rel: str) -> bytes | None:  # a zipped package: no links to follow
        f = root.joinpath(rel)
        try:
            return f.read_bytes() if f.is_file() else None
        except OSError:
            return None

    return read


@dataclass(frozen=True)
class Room:
    """What the app of a headset whose world is ``map`` (``in_map``) is told
    of the room: its mesh (``glb``, in ``map``, ROS axes; empty: none), shown
    in the desktop mode and published as the headset's spatial mesh when the
    page is asked to (``?mesh=room``), and the game's drop zone
    (``drop_zone``: ``center``, ``size``, ``height``, ``yaw_deg``; None:
    none). A headset in a world of its own is told neither: where the room
    is in that world is the alignment's to say, and the real room is in
    view."""

    glb: bytes = b""
    drop_zone: dict[str, Any] | None = None
    in_map: frozenset[str] = frozenset()


@dataclass
class Site:
    """The routing of one gateway's HTTP requests.

    ``tokens``/``token_humans`` as the server's (:class:`ServerConfig`);
    ``headsets`` the human ids the gateway serves; ``reach_m`` how close a
    human must be to grab; ``colours`` agent id -> ``#rrggbb``; ``room``
    the room and game a headset in ``map`` is shown."""

    workspace: str
    headsets: tuple[str, ...] = ()
    tokens: tuple[str, ...] = ()
    token_humans: tuple[tuple[str, frozenset[str]], ...] = ()
    reach_m: float = 1.0
    colours: dict[str, str] = field(default_factory=dict)
    files: FileReader = field(default_factory=package_reader)
    room: Room = field(default_factory=Room)

    def route(self, req: HttpRequest) -> Answer | NeedModel:
        head = req.method == "HEAD"
        if req.method not in ("GET", "HEAD"):
            return _text(405, "only GET and HEAD here\n", False, Auth.OPEN, ("Allow", "GET, HEAD"))
        path = req.path
        if path == "/":
            return self._static("index.html", req, head)
        if path == "/app/config.json":
            auth, human = self._auth(req)
            if auth is Auth.FAILED:
                return _text(401, "missing or wrong token\n", head, auth)
            return self._json(self.config(human), head, auth)
        if path.startswith("/app/"):
            rel = safe_relative(path[len("/app/") :])
            if rel is None:
                return _text(404, "not found\n", head)
            return self._static(rel, req, head)
        m = _MODEL.match(path)
        if m is not None:
            auth, _ = self._auth(req)
            if auth is Auth.FAILED:
                return _text(401, "missing or wrong token\n", head, auth)
            h = m.group(1)
            if not _HASH.match(h):
                return _text(400, "expected /models/<sha256 of the model, 64 lowercase hex digits>.glb\n", head, auth)
            if _etag_matches(req.if_none_match, f'"{h}"'):
                return Answer(304, (("ETag", f'"{h}"'), ("Cache-Control", MODEL_CACHE_CONTROL)), b"", auth)
            return NeedModel(h, head, auth)
        if path == "/room.glb":
            return self._room(req, head)
        return _text(404, "not found\n", head)

    def _room(self, req: HttpRequest, head: bool) -> Answer:
        auth, _ = self._auth(req)
        if auth is Auth.FAILED:
            return _text(401, "missing or wrong token\n", head, auth)
        glb = self.room.glb
        if not glb:
            return _text(404, "this gateway has no room mesh (its params.map)\n", head, auth)
        etag = f'"{hashlib.sha256(glb).hexdigest()[:32]}"'
        cache = (("ETag", etag), ("Cache-Control", "no-cache"))
        if _etag_matches(req.if_none_match, etag):
            return Answer(304, cache, b"", auth)
        headers = (("Content-Type", GLB_TYPE), ("Content-Length", str(len(glb))), *cache)
        return Answer(200, headers, b"" if head else glb, auth)

    # ------------------------------------------------------------------ models

    def model(self, need: NeedModel, glb: bytes | None) -> Answer:
        """The answer to ``need`` once the bus answered: the model's GLB bytes,
        or ``None`` when no store has that hash."""
        if glb is None:
            return _text(404, f"no model {need.model_hash}\n", need.head, need.auth)
        headers = (
            ("Content-Type", GLB_TYPE),
            ("Content-Length", str(len(glb))),
            ("ETag", f'"{need.model_hash}"'),
            ("Cache-Control", MODEL_CACHE_CONTROL),
        )
        return Answer(200, headers, b"" if need.head else glb, need.auth)

    def model_timeout(self, need: NeedModel) -> Answer:
        """No answer from the bus in time: 504."""
        return _text(504, f"model {need.model_hash}: the coordinator did not answer in time\n", need.head, need.auth)

    def model_unusable(self, need: NeedModel, why: str) -> Answer:
        """The store's bytes are not a model that converts to GLB: 502."""
        return _text(502, f"model {need.model_hash}: {why}\n", need.head, need.auth)

    # ------------------------------------------------------------------ the rest

    def config(self, human: str | None) -> dict[str, Any]:
        """``config.json``: what the app needs before it connects."""
        return {
            "workspace": self.workspace,
            "headsets": list(self.headsets),
            "human": human,
            "token_required": bool(self.tokens),
            "reach_m": self.reach_m,
            "colours": dict(self.colours),
            "map_worlds": sorted(self.room.in_map),
            "room": "/room.glb" if self.room.glb else None,
            "drop_zone": self.room.drop_zone,
        }

    def _auth(self, req: HttpRequest) -> tuple[Auth, str | None]:
        """The token check, and the one human the token speaks for (if one)."""
        if not self.tokens:
            return Auth.OPEN, None
        tok = matching_token(req.target, req.authorization, self.tokens)
        if tok is None:
            return Auth.FAILED, None
        humans = dict(self.token_humans).get(tok)
        return Auth.OK, next(iter(humans)) if humans is not None and len(humans) == 1 else None

    def _json(self, obj: dict[str, Any], head: bool, auth: Auth) -> Answer:
        body = json.dumps(obj).encode()
        headers = (
            ("Content-Type", "application/json"),
            ("Content-Length", str(len(body))),
            ("Cache-Control", "no-store"),
        )
        return Answer(200, headers, b"" if head else body, auth)

    def _static(self, rel: str, req: HttpRequest, head: bool) -> Answer:
        data = self.files(rel)
        if data is None:
            return _text(404, "not found\n", head)
        etag = f'"{hashlib.sha256(data).hexdigest()[:32]}"'
        cache = (("ETag", etag), ("Cache-Control", "no-cache"))
        if _etag_matches(req.if_none_match, etag):
            return Answer(304, cache)
        headers = (
            ("Content-Type", content_type(rel)),
            ("Content-Length", str(len(data))),
            ("X-Content-Type-Options", "nosniff"),
            *cache,
        )
        return Answer(200, headers, b"" if head else data)


class GlbCache:
    """Models' GLB bytes by hash, at most ``max_bytes`` together (the least
    recently served go first; a model larger than the whole is not kept)."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._items: OrderedDict[str, bytes] = OrderedDict()
        self.bytes = 0

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, model_hash: object) -> bool:
        return model_hash in self._items

    def get(self, model_hash: str) -> bytes | None:
        data = self._items.get(model_hash)
        if data is not None:
            self._items.move_to_end(model_hash)
        return data

    def put(self, model_hash: str, data: bytes) -> None:
        if len(data) > self.max_bytes:
            return
        old = self._items.pop(model_hash, None)
        if old is not None:
            self.bytes -= len(old)
        self._items[model_hash] = data
        self.bytes += len(data)
        while self.bytes > self.max_bytes:
            _, gone = self._items.popitem(last=False)
            self.bytes -= len(gone)
