"""Serve serialized ROS 2 messages to Foxglove over its WebSocket protocol (``foxglove-sdk``).

Every topic becomes a channel with message encoding ``cdr`` and a
``ros2msg`` schema holding the type's full definition, the same text a bag
of ours carries (:func:`crane_twin.bag.message_definition`), so Foxglove
decodes the live stream exactly as it decodes the bag, and one layout
(``foxglove/crane_twin.json``) serves both. Messages are passed on as the
bytes they came as: no decoding, no re-encoding.

Latched topics (``/robot_description``, ``/tf_static``, the comfort report)
keep their last message, which a client that subscribes later is sent at
once, as a transient-local ROS subscriber would get it. The server also
broadcasts the data's own time (simulation time or bag time,
``Capability.Time``), so Foxglove's clock follows the twin, as
foxglove_bridge does with ``use_sim_time``.
"""
from __future__ import annotations

import logging
import threading

from crane_twin.bag import message_definition
from crane_twin.errors import CraneTwinError

__all__ = ["FoxgloveView", "ViewError", "DEFAULT_PORT", "HANDSHAKE_HINT", "SUBPROTOCOL", "check_port",
           "hint_refused_clients"]

DEFAULT_PORT = 8765
#: Smallest step of the broadcast time [ns of data time]: 10 ms, the /clock period.
TIME_STEP_NS = 10_000_000
#: The WebSocket subprotocol foxglove-sdk speaks (Foxglove's app and the tests connect with it).
#: foxglove-sdk 0.30 accepts only it (and its ``.1`` revision); its ``start_server`` has no
#: option to offer ``foxglove.websocket.v1`` too, which older clients ask for (docs/view.md).
SUBPROTOCOL = "foxglove.sdk.v1"
#: The logger foxglove-sdk reports a refused client on ("Dropping client ...: handshake failed").
SDK_SERVER_LOGGER = "foxglove.websocket.server"
HANDSHAKE_HINT = (f"hint: this server speaks the WebSocket subprotocol {SUBPROTOCOL} (foxglove-sdk); a client "
                  "that offers only foxglove.websocket.v1 (an older Foxglove app, Lichtblick before its "
                  f"{SUBPROTOCOL} support, a ws-protocol client) is refused with HTTP 400: update the client "
                  "(docs/view.md)")


class _HandshakeHint(logging.Filter):
    """Adds :data:`HANDSHAKE_HINT` to foxglove-sdk's "handshake failed" record, which names no reason."""

    def filter(self, record):
        if "handshake failed" in record.getMessage() and HANDSHAKE_HINT not in record.getMessage():
            record.msg, record.args = f"{record.getMessage()}; {HANDSHAKE_HINT}", ()
        return True


def hint_refused_clients() -> None:
    """Install the hint on foxglove-sdk's server logger (once per process)."""
    logger = logging.getLogger(SDK_SERVER_LOGGER)
    if not any(isinstance(f, _HandshakeHint) for f in logger.filters):
        logger.addFilter(_HandshakeHint())


class ViewError(CraneTwinError):
    """The Foxglove server cannot start (port taken, foxglove-sdk missing)."""


def check_port(host: str, port: int) -> None:
    """Raise ViewError if ``port`` cannot be listened on at ``host`` (taken, or out of range)."""
    import socket

    if not (isinstance(port, int) and 1 <= port <= 65535):
        raise ViewError(f"--view-port {port!r} must be a TCP port 1..65535")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as error:
            raise ViewError(f"--view-port {port}: cannot listen on {host}:{port} ({error.strerror}); "
                            "choose another port") from None


def _listener_class():
    from foxglove.websocket import ServerListener

    class _Latch(ServerListener):
        """Sends a latched topic's last message to a client that subscribes to it."""

        def __init__(self, view):
            self.view = view

        def on_subscribe(self, client, channel):
            self.view._send_latched(channel.topic, client.id)

    return _Latch


class FoxgloveView:
    """A Foxglove WebSocket server fed with CDR messages.

    Add the topics known in advance, then :meth:`start`: a client then gets
    every channel in its first advertisement. (A channel created while a
    client is connected is advertised at once, but foxglove-sdk 0.30 may
    refuse a subscription that follows that advertisement within a
    millisecond, "attempted to subscribe to unknown channel"; Foxglove's app
    subscribes later, a test client at once.)

    Parameters
    ----------
    host : str
        Address to listen on (default loopback only).
    port : int
        TCP port; 0 picks a free one (see :attr:`port`).
    name : str
        Server name shown by Foxglove.

    Raises
    ------
    ViewError
        foxglove-sdk is not installed, or the port cannot be bound.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, name: str = "crane_twin"):
        try:
            from foxglove.websocket import Capability

            import foxglove
        except ImportError:
            raise ViewError("viewing needs the foxglove-sdk package (pip install 'crane_twin[view]' "
                            "or pip install foxglove-sdk)") from None
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise ViewError(f"view port {port!r} must be an integer 0..65535 (0: any free port)")
        self._foxglove = foxglove
        self._lock = threading.Lock()
        self._channels = {}
        self._latched = {}  # topic -> last message (bytes, log time) of a latched topic
        self._time_ns = None  # the last time broadcast
        self._context = foxglove.Context()  # a context of our own: nothing else logs into this server
        self._start_args = dict(name=name, host=host, port=port, context=self._context,
                                capabilities=[Capability.Time], server_listener=_listener_class()(self))
        self.server = None
        self.host = host
        self.port = port
        hint_refused_clients()

    def start(self) -> FoxgloveView:
        """Start serving (idempotent); :attr:`port` is then the bound port.

        Raises
        ------
        ViewError
            The port cannot be bound.
        """
        if self.server is None:
            try:
                self.server = self._foxglove.start_server(**self._start_args)
            except Exception as error:  # the SDK raises its own error types (e.g. address in use)
                raise ViewError(f"cannot serve Foxglove on {self.host}:{self.port}: {error}; choose another "
                                "port with --view-port") from None
            self.port = self.server.port
        return self

    @property
    def url(self) -> str:
        """``ws://host:port`` to open in Foxglove (Open connection -> Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    def add_topic(self, topic: str, type_name: str, latched: bool = False, schema_text: str | None = None):
        """Advertise ``topic`` (idempotent). ``schema_text``: default the installed definition."""
        with self._lock:
            if topic in self._channels:
                return
            text = schema_text if schema_text is not None else message_definition(type_name)
            schema = self._foxglove.Schema(name=type_name, encoding="ros2msg", data=text.encode("utf-8"))
            self._channels[topic] = self._foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                                           context=self._context)
            if latched:
                self._latched.setdefault(topic, None)

    @property
    def topics(self) -> list:
        with self._lock:
            return list(self._channels)

    def log(self, topic: str, data: bytes, log_ns: int) -> None:
        """Send one serialized message (to every subscribed client) stamped ``log_ns`` [ns]."""
        channel = self._channels[topic]
        if topic in self._latched:
            with self._lock:
                self._latched[topic] = (bytes(data), int(log_ns))
        channel.log(bytes(data), log_time=int(log_ns))

    def broadcast_time(self, t_ns: int) -> None:
        """The data's current time [ns] (Foxglove's clock in live mode).

        Sent when it has moved on by :data:`TIME_STEP_NS` or gone back (a
        looped replay): every call is a frame to every client, and a replay
        calls it per message (8 000 a second).
        """
        t_ns = int(t_ns)
        if self.server is None:
            return
        if self._time_ns is None or t_ns < self._time_ns or t_ns - self._time_ns >= TIME_STEP_NS:
            self._time_ns = t_ns
            self.server.broadcast_time(t_ns)

    def _send_latched(self, topic, client_id):
        with self._lock:
            last = self._latched.get(topic)
            channel = self._channels.get(topic)
        if last is not None and channel is not None:
            channel.log(last[0], log_time=last[1], sink_id=client_id)

    def close(self) -> None:
        """Stop the server (idempotent)."""
        server, self.server = self.server, None
        if server is not None:
            server.stop()
