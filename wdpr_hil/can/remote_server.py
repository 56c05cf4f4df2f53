"""A python-can-remote server for the rig emulator's bus, on a loopback address.

The kernels of these machines have no CAN, and python-can's ``virtual`` bus lives in
one process.  `python-can-remote <https://pypi.org/project/python-can-remote/>`_ carries
CAN frames between processes over a WebSocket: its ``RemoteServer`` holds a bus, and
clients open ``can.Bus(interface="remote", channel="ws://HOST:PORT/")``.  Hosting the
server inside ``wdpr-hil emulate-rig`` on the emulator's own ``virtual`` channel halves
the socket hops of a frame (harness -> server -> emulator, instead of harness -> server
-> second client): the emulator reads and writes the channel directly.

The server listens on loopback addresses only (``127.0.0.0/8``, ``::1``): anyone who
reaches it can put frames on the rig's bus.
"""

import contextlib
import ipaddress
import threading


def loopback_address(text):
    """Parse ``HOST:PORT`` of a loopback address (the server is not for the network).

    Parameters
    ----------
    text : str
        ``127.0.0.1:PORT`` (any 127.x.y.z), ``localhost:PORT`` or ``[::1]:PORT``; PORT
        in 0-65535 (0: any free port).

    Returns
    -------
    (str, int)
        Host (as given, brackets removed) and port.

    Raises
    ------
    ValueError
        Not HOST:PORT, a port out of range, or a host that is not a loopback address.
    """
    host, sep, port_text = text.rpartition(":")
    if not sep or not host or not port_text.isdigit():
        raise ValueError(f"expected HOST:PORT (e.g. 127.0.0.1:54701), got {text!r}")
    port = int(port_text)
    if port > 65535:
        raise ValueError(f"port {port} out of range 0-65535")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if host != "localhost":
        try:
            loopback = ipaddress.ip_address(host).is_loopback
        except ValueError:
            raise ValueError(f"{host!r} is not an IP address or localhost") from None
        if not loopback:
            raise ValueError(f"{host} is not a loopback address: the server would let "
                             "anyone on the network put frames on the rig's bus")
    return host, port


@contextlib.contextmanager
def remote_server(host, port, interface, channel, fd):
    """Serve the bus ``interface``/``channel`` to python-can-remote clients while inside.

    Each client that connects gets a bus of its own on that interface and channel (the
    server's configuration overrides the client's request), so with ``virtual`` the
    clients and the process that opened the channel share one bus.  The server runs in
    a daemon thread (python-can-remote's threading HTTP server: two threads per client).

    Parameters
    ----------
    host : str
        Loopback address to listen on (see :func:`loopback_address`).
    port : int
        TCP port; 0 picks a free one.
    interface, channel : str
        The python-can bus to serve.
    fd : bool
        CAN FD, forced on every client's bus.

    Yields
    ------
    str
        The channel clients open: ``ws://HOST:PORT/`` with the port bound.
    """
    loopback_address(f"{host}:{port}")  # refuse a non-loopback address here too
    from can_remote import RemoteServer
    server = RemoteServer(host, port, interface=interface, channel=channel, fd=fd,
                          receive_own_messages=False)
    thread = threading.Thread(target=server.serve_forever, name="can-remote-server",
                              daemon=True)
    thread.start()
    bound = server.server_address[1]
    url_host = f"[{host}]" if ":" in host else host
    try:
        yield f"ws://{url_host}:{bound}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)
