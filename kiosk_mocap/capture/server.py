"""The control socket: a Unix stream socket speaking the JSON-lines protocol (`protocol`),
served by asyncio in a thread of its own so that nothing a client does can hold up capture.

Who may connect is checked on every connection with SO_PEERCRED (and SO_PEERGROUPS for the
peer's supplementary groups), not only by the socket file's mode: the service's own user,
root, and members of the configured group. Each subscribed viewer gets the latest state at its
own rate; a viewer that does not read is skipped (it gets only the newest state once it reads
again) and dropped when it has not taken a line for `STUCK_S`. The capture loop only ever hands
the server a finished event; it never waits for a viewer.
"""

from __future__ import annotations

import asyncio
import contextlib
import grp
import logging
import os
import pwd
import socket
import stat
import struct
import threading
import time
from pathlib import Path

from ..errors import KioskError
from . import protocol as P

log = logging.getLogger("kiosk_mocap.capture")

SO_PEERGROUPS = getattr(socket, "SO_PEERGROUPS", 59)      # Linux 4.13+
MAX_CLIENTS = 64
STUCK_S = 5.0               # a viewer that took no line for this long is disconnected
MAX_BUFFERED = 256 << 10    # ... as is one with this much unsent
DEFAULT_HZ = 15.0
MAX_HZ = 30.0
MIN_HZ = 0.2


class SocketInUse(KioskError):
    pass


def peer_credentials(sock: socket.socket) -> tuple[int, int, int, tuple[int, ...]]:
    """(pid, uid, gid, supplementary gids) of the process at the other end of `sock`."""
    pid, uid, gid = struct.unpack("3i", sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED,
                                                        struct.calcsize("3i")))
    try:
        raw = sock.getsockopt(socket.SOL_SOCKET, SO_PEERGROUPS, 4 * 256)
        groups = struct.unpack(f"{len(raw) // 4}I", raw)
    except OSError:
        # an older kernel: the group database says what the user belongs to
        try:
            name = pwd.getpwuid(uid).pw_name
            groups = tuple(g.gr_gid for g in grp.getgrall() if name in g.gr_mem)
        except KeyError:
            groups = ()
    return pid, uid, gid, tuple(groups)


class Access:
    """Who may use the service: its own user, root, and members of `group` (a name)."""

    def __init__(self, group: str | None):
        self.group = group or None
        self.gid: int | None = None
        if self.group:
            try:
                self.gid = grp.getgrnam(self.group).gr_gid
            except KeyError:
                log.warning("socket group %r does not exist: only root and this service's "
                            "user may connect", self.group)

    def allows(self, uid: int, gid: int, groups: tuple[int, ...]) -> bool:
        if uid in (0, os.geteuid()):
            return True
        return self.gid is not None and (gid == self.gid or self.gid in groups)


def _user_name(uid: int) -> str:
    try:
        return pwd.getpwuid(uid).pw_name
    except KeyError:
        return str(uid)


def bind_control_socket(path: Path, access: Access) -> socket.socket:
    """A listening socket at `path`. SocketInUse when a service already answers there; a
    stale socket file (its service died) is replaced."""
    path = Path(path)
    if len(os.fsencode(path)) >= 108:
        raise KioskError("the socket path is too long for a Unix socket (107 bytes at most)",
                         path, hint="choose a shorter --socket path")
    parent = path.parent
    if not parent.is_dir():
        try:
            parent.mkdir(parents=True, mode=0o750)
        except OSError as exc:
            raise KioskError(f"cannot create the socket's folder: {exc.strerror}", parent,
                             hint="choose another --socket, or create the folder") from None
    if path.exists() or path.is_symlink():
        if not stat.S_ISSOCK(os.lstat(path).st_mode):
            raise KioskError("exists and is not a socket", path,
                             hint="remove it or choose another --socket path")
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        probe.settimeout(1.0)
        try:
            probe.connect(os.fspath(path))
        except OSError:
            path.unlink()             # nobody listens: left behind by a service that died
        else:
            raise SocketInUse("another capture service is already listening on this socket",
                              path, hint="stop it first (kiosk-mocap ctl status shows it), or "
                                         "give this one its own --socket")
        finally:
            probe.close()
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.bind(os.fspath(path))
    except OSError as exc:
        sock.close()
        raise KioskError(f"cannot listen on the socket: {exc.strerror}", path,
                         hint="choose another --socket path") from None
    # The file mode is the first gate (owner and group may connect); SO_PEERCRED the second.
    os.chmod(path, 0o660)
    if access.gid is not None:
        with contextlib.suppress(PermissionError):
            os.chown(path, -1, access.gid)
    sock.listen(16)
    sock.setblocking(False)
    return sock


class _Viewer:
    def __init__(self, hz: float):
        self.period = 1.0 / hz
        self.next_due = 0.0
        self.latest: bytes | None = None      # the newest state line not yet sent
        self.last_state: str | None = None
        self.events: list[bytes] = []         # take events: every one is sent
        self.wake = asyncio.Event()
        self.sent = 0
        self.skipped = 0


class _Connection:
    def __init__(self, server: "ControlServer", reader, writer, peer: str):
        self.server = server
        self.reader = reader
        self.writer = writer
        self.peer = peer
        self.viewer: _Viewer | None = None
        self.closed = False
        self.last_progress = time.monotonic()

    def send(self, obj_or_line) -> None:
        line = obj_or_line if isinstance(obj_or_line, bytes) else P.encode(obj_or_line)
        if self.closed:
            return
        if self.writer.transport.get_write_buffer_size() > MAX_BUFFERED:
            self.drop("it stopped reading")
            return
        self.writer.write(line)

    def drop(self, why: str) -> None:
        if not self.closed:
            self.closed = True
            log.info("client %s disconnected: %s", self.peer, why)
            self.writer.transport.abort()


class ControlServer:
    def __init__(self, service, sock: socket.socket, access: Access, path: Path):
        self.service = service
        self.sock = sock
        self.access = access
        self.path = path
        self._inode = os.stat(path).st_ino     # the file we bound, to remove only that one
        self.loop: asyncio.AbstractEventLoop | None = None
        self._connections: set[_Connection] = set()
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._stop: asyncio.Event | None = None
        self.refused = 0

    # -- lifetime (any thread) ---------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="capture-control", daemon=True)
        self._thread.start()
        self._ready.wait(10)

    def stop(self) -> None:
        if self.loop is not None and self._stop is not None:
            self.loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(5)
        with contextlib.suppress(FileNotFoundError):
            # only our own socket: another service may have taken the path since
            if os.stat(self.path).st_ino == self._inode:
                os.unlink(self.path)
        self.sock.close()

    @property
    def viewers(self) -> int:
        return sum(1 for c in self._connections if c.viewer is not None and not c.closed)

    # -- events from the capture loop (any thread) --------------------------------------------
    def publish_state(self, event: dict) -> None:
        if self.loop is not None:
            self.loop.call_soon_threadsafe(self._fan_out_state, event)

    def publish_take(self, event: dict) -> None:
        if self.loop is not None:
            self.loop.call_soon_threadsafe(self._fan_out_take, event)

    def _fan_out_state(self, event: dict) -> None:
        now = time.monotonic()
        line = None
        for c in list(self._connections):
            v = c.viewer
            if v is None or c.closed:
                continue
            changed = event["state"] != v.last_state
            if now < v.next_due and not changed:
                continue
            line = line or P.encode(event)
            if v.latest is not None:
                v.skipped += 1                # it has not taken the last one yet
            v.latest = line
            v.last_state = event["state"]
            v.next_due = max(v.next_due + v.period, now) if now - v.next_due < v.period \
                else now + v.period
            v.wake.set()

    def _fan_out_take(self, event: dict) -> None:
        line = P.encode(event)
        for c in list(self._connections):
            if c.viewer is not None and not c.closed:
                c.viewer.events.append(line)
                c.viewer.wake.set()

    # -- the loop ----------------------------------------------------------------------------
    def _run(self) -> None:
        self.loop = asyncio.new_event_loop()
        try:
            self.loop.run_until_complete(self._serve())
        finally:
            self.loop.close()

    async def _serve(self) -> None:
        self._stop = asyncio.Event()
        server = await asyncio.start_unix_server(self._handle, sock=self.sock)
        self._ready.set()
        watchdog = asyncio.ensure_future(self._watch_viewers())
        try:
            await self._stop.wait()
        finally:
            watchdog.cancel()
            server.close()
            for c in list(self._connections):
                c.drop("the service is stopping")
            with contextlib.suppress(Exception):
                await asyncio.wait_for(server.wait_closed(), 2)

    async def _watch_viewers(self) -> None:
        while True:
            await asyncio.sleep(1.0)
            now = time.monotonic()
            for c in list(self._connections):
                v = c.viewer
                if v is not None and (v.latest or v.events) and now - c.last_progress > STUCK_S:
                    c.drop(f"it took no event for {STUCK_S:g} s")

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        sock = writer.get_extra_info("socket")
        try:
            pid, uid, gid, groups = peer_credentials(sock)
        except OSError:
            writer.transport.abort()
            return
        peer = f"pid {pid} ({_user_name(uid)})"
        if not self.access.allows(uid, gid, groups):
            self.refused += 1
            log.warning("refused a connection from %s, uid %d: not this service's user, root "
                        "or a member of group %s", peer, uid, self.access.group or "(none set)")
            # Let its first request arrive (a second at most) before answering and closing,
            # so that the refusal is what the client reads, not a broken pipe.
            with contextlib.suppress(Exception):
                await asyncio.wait_for(reader.readline(), 1.0)
            writer.write(P.encode(P.error_reply(None, P.FORBIDDEN, (
                f"user {_user_name(uid)} may not use this capture service; ask for membership "
                f"of group {self.access.group}" if self.access.group else
                f"user {_user_name(uid)} may not use this capture service"))))
            with contextlib.suppress(Exception):
                await asyncio.wait_for(writer.drain(), 1)
            writer.close()
            return
        if len(self._connections) >= MAX_CLIENTS:
            writer.write(P.encode(P.error_reply(None, P.BUSY, "too many clients are connected")))
            writer.close()
            return
        conn = _Connection(self, reader, writer, peer)
        self._connections.add(conn)
        sender = None
        try:
            async for line in self._lines(conn):
                if line is None:
                    conn.send(P.error_reply(None, P.TOO_LARGE,
                                            f"a request line may be {P.MAX_LINE} bytes at most"))
                else:
                    await self._answer(conn, line)
                    if conn.viewer is not None and sender is None:
                        sender = asyncio.ensure_future(self._send_events(conn))
                if conn.closed:
                    break
                await self._drained(conn)
        except (ConnectionError, OSError):
            pass
        finally:
            if sender is not None:
                # A viewer may just listen: keep sending until it hangs up or is dropped.
                with contextlib.suppress(asyncio.CancelledError, ConnectionError, OSError):
                    if not conn.closed and not reader.at_eof():
                        await sender
                sender.cancel()
            conn.closed = True
            self._connections.discard(conn)
            writer.transport.abort()

    async def _drained(self, conn: _Connection) -> None:
        try:
            await asyncio.wait_for(conn.writer.drain(), STUCK_S)
            conn.last_progress = time.monotonic()
        except asyncio.TimeoutError:
            conn.drop("it does not read its replies")

    async def _lines(self, conn: _Connection):
        """Request lines; None for a line over MAX_LINE (skipped to its end, never stored)."""
        buffer = bytearray()
        skipping = False
        while not conn.closed:
            chunk = await conn.reader.read(65536)
            if not chunk:
                return
            buffer += chunk
            while True:
                end = buffer.find(b"\n")
                if end < 0:
                    if len(buffer) > P.MAX_LINE:
                        if not skipping:
                            skipping = True
                            yield None
                        buffer.clear()
                    break
                line = bytes(buffer[:end])
                del buffer[:end + 1]
                if skipping:
                    skipping = False
                    continue
                if len(line) > P.MAX_LINE:
                    yield None
                elif line.strip():
                    yield line

    async def _answer(self, conn: _Connection, line: bytes) -> None:
        try:
            req = P.parse_request(line)
        except P.RequestError as exc:
            conn.send(P.error_reply(exc.request_id, exc.code, exc.message))
            return
        try:
            data = await self._dispatch(conn, req)
        except P.ProtocolError as exc:
            conn.send(P.error_reply(req.id, exc.code, exc.message))
        except Exception as exc:            # a bug: the client hears of it, the service stays up
            log.exception("request %s failed", req.cmd)
            conn.send(P.error_reply(req.id, P.INTERNAL, f"the service failed: {exc}"))
        else:
            conn.send(P.reply(req.id, data))

    async def _dispatch(self, conn: _Connection, req: P.Request) -> dict:
        s = self.service
        if req.cmd == "status":
            return s.status()
        if req.cmd == "subscribe":
            hz = float(req.args.get("hz") or DEFAULT_HZ)
            hz = min(MAX_HZ, max(MIN_HZ, hz))
            if conn.viewer is None:
                conn.viewer = _Viewer(hz)
            else:
                conn.viewer.period = 1.0 / hz
            event = s.latest_event()
            if event is not None:
                conn.viewer.latest = P.encode(event)
                conn.viewer.last_state = event["state"]
                conn.viewer.wake.set()
            return {"hz": hz}
        if req.cmd == "takes":
            return await asyncio.to_thread(s.list_takes)
        if req.cmd == "delete":
            return await asyncio.to_thread(s.delete_take, req.args["id"])
        return await asyncio.wrap_future(s.submit(req.cmd, req.args))

    async def _send_events(self, conn: _Connection) -> None:
        v = conn.viewer
        while not conn.closed:
            await v.wake.wait()
            v.wake.clear()
            lines, v.events = v.events, []
            if v.latest is not None:
                lines.append(v.latest)
                v.latest = None
            for line in lines:
                conn.send(line)
            v.sent += len(lines)
            if conn.closed:
                return
            try:
                await asyncio.wait_for(conn.writer.drain(), STUCK_S)
            except asyncio.TimeoutError:
                conn.drop(f"it took no event for {STUCK_S:g} s")
                return
            except (ConnectionError, OSError):
                conn.closed = True
                return
            conn.last_progress = time.monotonic()
