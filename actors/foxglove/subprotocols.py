"""Both Foxglove WebSocket subprotocols on one port, in front of foxglove-sdk's server.

foxglove-sdk's server accepts only ``foxglove.sdk.v1`` and answers HTTP 400 to anything else.
The official protocol client on npm (``@foxglove/ws-protocol``), the Lichtblick viewer and older
Foxglove Studio builds ask for ``foxglove.websocket.v1``: the same protocol under its former name
(advertise, subscribe, binary messageData frames alike). The proxy listens on the public port,
renames the requested subprotocol in a client's upgrade request, renames it back in the server's
101 answer, and from then on copies bytes both ways unchanged. A client asking for
``foxglove.sdk.v1`` passes through as it is.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import socket

SDK = "foxglove.sdk.v1"
LEGACY = "foxglove.websocket.v1"
"""The subprotocol of ``@foxglove/ws-protocol`` and Lichtblick."""
HEADER = b"sec-websocket-protocol"
HEAD_END = b"\r\n\r\n"
CHUNK_BYTES = 1 << 16


def offered(head: bytes) -> list[str]:
    """The subprotocols named in an HTTP head's Sec-WebSocket-Protocol lines, in order."""
    found: list[str] = []
    for line in head.split(b"\r\n")[1:]:
        name, _, value = line.partition(b":")
        if name.strip().lower() == HEADER:
            found += [token.strip().decode("latin-1") for token in value.split(b",") if token.strip()]
    return found


def renamed(head: bytes, *, old: str, new: str) -> bytes:
    """The HTTP head with the subprotocol ``old`` named ``new`` in its Sec-WebSocket-Protocol lines."""
    lines = head.split(b"\r\n")
    for i, line in enumerate(lines[1:], start=1):
        name, _, value = line.partition(b":")
        if name.strip().lower() == HEADER:
            tokens = [token.strip().decode("latin-1") for token in value.split(b",")]
            joined = ", ".join(new if token == old else token for token in tokens)
            lines[i] = name + b": " + joined.encode("latin-1")
    return b"\r\n".join(lines)


class SubprotocolProxy:
    """Listens on host:port and relays every connection to the server on host:upstream_port."""

    def __init__(self, *, host: str, upstream_port: int) -> None:
        self.host = host
        self.upstream_port = upstream_port
        self.port = 0
        """The bound port, once started."""
        self._server: asyncio.Server | None = None
        self._relays: set[asyncio.Task[None]] = set()

    async def start(self, *, port: int | None, default_port: int) -> bool:
        """Bind ``port``, or when it is None ``default_port`` and, if that is taken, any free port.

        Returns whether the default port was taken. OSError if an explicit port cannot be bound.
        """
        try:
            self._server = await self._listen(default_port if port is None else port)
            taken = False
        except OSError as exc:
            if port is not None or exc.errno != errno.EADDRINUSE:
                raise
            self._server = await self._listen(0)
            taken = True
        self.port = self._server.sockets[0].getsockname()[1]
        return taken

    async def _listen(self, port: int) -> asyncio.Server:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            # No SO_REUSEADDR: a port another server listens on must be refused, not shared.
            sock.bind((self.host, port))
        except OSError:
            sock.close()
            raise
        return await asyncio.start_server(self._accept, sock=sock)

    def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.get_running_loop().create_task(self._relay(reader, writer))
        self._relays.add(task)
        task.add_done_callback(self._relays.discard)

    async def _relay(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        upstream: asyncio.StreamWriter | None = None
        try:
            head = await reader.readuntil(HEAD_END)
            protocols = offered(head)
            legacy = LEGACY in protocols and SDK not in protocols
            if legacy:
                head = renamed(head, old=LEGACY, new=SDK)
            up_reader, upstream = await asyncio.open_connection(self.host, self.upstream_port)
            upstream.write(head)
            answer = await up_reader.readuntil(HEAD_END)
            writer.write(renamed(answer, old=SDK, new=LEGACY) if legacy else answer)
            await asyncio.gather(_pipe(reader, upstream), _pipe(up_reader, writer))
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, OSError):
            pass  # a client that hung up or sent no HTTP head: nothing to relay
        finally:
            for stream in (writer, upstream):
                if stream is not None:
                    stream.close()

    async def stop(self) -> None:
        """Stop listening and cut every relayed connection."""
        if self._server is not None:
            self._server.close()
            self._server = None
        for task in list(self._relays):
            task.cancel()
        for task in list(self._relays):
            with contextlib.suppress(asyncio.CancelledError):
                await task


async def _pipe(source: asyncio.StreamReader, sink: asyncio.StreamWriter) -> None:
    """Copy until end of stream, then close the sink (so the other direction ends too)."""
    try:
        while data := await source.read(CHUNK_BYTES):
            sink.write(data)
            await sink.drain()
    except OSError:
        pass
    finally:
        sink.close()
