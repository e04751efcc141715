"""The editor's server: the page and its WebSocket on one port of 127.0.0.1, behind a token.

It is the ``websockets`` package alone (its asyncio server answers the page's plain HTTP request
too): one pinned dependency, no ASGI stack, and the socket's messages are the session's, passed
through as JSON. Everything but ``GET /?token=…`` and the socket ``/ws?token=…`` is refused
(403 without the token, 404 elsewhere); the socket also refuses another page's origin.

Client → server, one JSON object a message:

* {"type": "edit", "edit": {"op": …}} — an edit (``spacetime.edit.edits``)
* {"type": "undo"}, {"type": "redo"}, {"type": "cancel"}
* {"type": "window", "window": "auto" | "whole" | [t0, t1]}
* {"type": "save", "out": optional folder, "scene_path": optional file}

Server → client: the session's messages ("scene", "status", "motion", "cancelled", "error",
"saved"; ``spacetime.edit.worker``), each to every client.
"""

from __future__ import annotations

import asyncio
import json
import secrets
import threading
from concurrent.futures import ThreadPoolExecutor
from http import HTTPStatus
from urllib.parse import parse_qs, urlsplit

from spacetime.core.errors import SpacetimeError
from spacetime.edit.page import editor_html


class EditServer:
    """Serve a Session on 127.0.0.1:port (0: a free one) until ``stop``; ``url`` has the token."""

    def __init__(self, session, port: int = 0, host: str = "127.0.0.1"):
        if host not in ("127.0.0.1", "localhost", "::1"):
            raise SpacetimeError(f"the editor serves this machine only (127.0.0.1), not {host!r}")
        self.session, self.host, self.port = session, "127.0.0.1", port
        self.token = secrets.token_urlsafe(24)
        self.clients: set = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="spacetime-edit")  # edits in order
        self._stopped = None
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/?token={self.token}"

    # ------------------------------------------------------------------ running
    def start(self) -> EditServer:
        """Serve in a thread of its own; returns once the port is bound."""
        self._thread = threading.Thread(target=self._run, name="spacetime-edit-server", daemon=True)
        self._thread.start()
        self._ready.wait(30)
        if self.error is not None:
            raise self.error
        return self

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as e:  # (a bind failure: said by start)
            self.error = e if isinstance(e, SpacetimeError) else SpacetimeError(f"the editor's server stopped: {e}")
            self._ready.set()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stopped = asyncio.Event()
        self.session.listeners.append(self._from_session)
        try:
            server = await serve(
                self._socket,
                self.host,
                self.port,
                process_request=self._http,
                max_size=2**22,
                compression=None,
            )
        except OSError as e:
            raise SpacetimeError(
                f"--port: cannot serve on 127.0.0.1:{self.port} ({e.strerror or e}); give another port, or 0"
            ) from None
        async with server:
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            await self._stopped.wait()

    def stop(self) -> None:
        """Stop serving (a second call does nothing)."""
        if self._from_session in self.session.listeners:
            self.session.listeners.remove(self._from_session)
        if self._loop is not None and self._stopped is not None and not self._loop.is_closed():
            try:
                self._loop.call_soon_threadsafe(self._stopped.set)
            except RuntimeError:  # the loop closed meanwhile: nothing left to stop
                pass
        if self._thread is not None:
            self._thread.join(5)
        self._pool.shutdown(wait=False, cancel_futures=True)

    def serve_forever(self) -> None:
        """Block until interrupted (Ctrl-C), then stop."""
        if self._thread is None:
            self.start()
        try:
            while self._thread.is_alive():
                self._thread.join(0.5)
        finally:
            self.stop()

    # ------------------------------------------------------------------ HTTP
    def _authorized(self, path: str) -> bool:
        token = parse_qs(urlsplit(path).query).get("token", [""])[0]
        return secrets.compare_digest(token, self.token)

    def _http(self, connection, request):
        """The page for GET /; the socket's handshake for /ws; nothing else."""
        route = urlsplit(request.path).path
        if route not in ("/", "/ws"):
            return connection.respond(HTTPStatus.NOT_FOUND, "not found\n")
        if not self._authorized(request.path):
            return connection.respond(
                HTTPStatus.FORBIDDEN, "the editor's URL needs its token (printed by spacetime edit)\n"
            )
        if route == "/ws":
            origin = request.headers.get("Origin")
            if origin is not None and origin not in (f"http://127.0.0.1:{self.port}", f"http://localhost:{self.port}"):
                return connection.respond(HTTPStatus.FORBIDDEN, "another page's origin\n")
            return None  # the WebSocket handshake goes on
        ws = f"ws://127.0.0.1:{self.port}/ws?token={self.token}"
        response = connection.respond(HTTPStatus.OK, editor_html(self.session, ws, self.port))
        response.headers["Content-Type"] = "text/html; charset=utf-8"
        response.headers["Cache-Control"] = "no-store"
        return response

    # ------------------------------------------------------------------ the socket
    async def _socket(self, ws) -> None:
        self.clients.add(ws)
        try:
            await ws.send(_dump(self.session.state() | {"terms": terms()}))
            if self.session.shown is not None:
                await ws.send(_dump(self.session.shown))
            async for text in ws:
                try:
                    msg = json.loads(text)
                except ValueError:
                    await ws.send(_dump(_error("the message is not JSON", None)))
                    continue
                reply = await self._loop.run_in_executor(self._pool, self._command, msg)
                if reply is not None:
                    await ws.send(_dump(reply))
        except Exception:  # a client that went away mid-message
            pass
        finally:
            self.clients.discard(ws)

    def _command(self, msg) -> dict | None:
        """Carry out a client's message on the session; an error message for a bad one."""
        if not isinstance(msg, dict):
            return _error("a message is a JSON object with a type", "type")
        kind = msg.get("type")
        s = self.session
        try:
            if kind == "edit":
                s.edit(msg.get("edit") if isinstance(msg.get("edit"), dict) else {})
            elif kind == "undo":
                s.undo()
            elif kind == "redo":
                s.redo()
            elif kind == "window":
                s.set_window(msg.get("window", "auto"))
            elif kind == "cancel":
                s.cancel()
            elif kind == "save":
                s.save(msg.get("out"), msg.get("scene_path"), wait=False)
            else:
                return _error(f"unknown message type {kind!r}; one of edit, undo, redo, window, cancel, save", "type")
        except SpacetimeError as e:
            return _error(getattr(e, "message", str(e)), getattr(e, "field", None), (msg.get("edit") or {}).get("op"))
        return None

    def _from_session(self, msg: dict) -> None:
        """A session message (from its reader thread) to every client, on the server's loop."""
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        text = _dump(msg)
        loop.call_soon_threadsafe(self._broadcast, text)

    def _broadcast(self, text: str) -> None:
        from websockets.asyncio.server import broadcast

        broadcast(self.clients, text)


def _error(message: str, field, op=None) -> dict:
    return {"type": "error", "gen": None, "message": message, "field": field, "op": op}


def _dump(msg: dict) -> str:
    return json.dumps(msg, separators=(",", ":"), allow_nan=False, default=_default)


def _default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def terms() -> list[dict]:
    """The objective's terms a user can add: name, help, the parameters it needs (``params``:
    no default) and those it may take (``optional``)."""
    import dataclasses

    from spacetime.task.objectives import TERMS

    out = []
    for name, cls in TERMS.items():
        fields = dataclasses.fields(cls) if dataclasses.is_dataclass(cls) else ()
        missing = dataclasses.MISSING
        needs = [f.name for f in fields if f.default is missing and f.default_factory is missing]
        optional = [f.name for f in fields if f.name not in needs]
        out.append({"name": name, "description": cls.description, "params": needs, "optional": optional})
    return out
