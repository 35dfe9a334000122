"""Lab Streaming Layer on one machine: pinfollow's liblsl settings and the discovery relay.

liblsl finds streams with UDP queries. A resolver with liblsl's default settings (as
LabRecorder runs) sends each query to the multicast groups and the broadcast address of
its network interfaces and to ``127.0.0.1`` on the multicast port (16571). An outlet
answers a query through its *responders*, sockets bound to that port, and through its
unicast service socket, bound to a port of its own in 16572…16603.

* Responders bound to the wildcard address (liblsl's default) answer queries from every
  machine on the network: the streams are visible beyond this machine.
* Responders bound to ``127.0.0.1`` (``ListenAddress = 127.0.0.1``, ``ResolveScope =
  machine``) answer only queries sent to ``127.0.0.1``; but Linux hands a datagram sent to
  one address and port to a single socket (the newest bound), so when two processes
  publish streams, a default resolver finds only the newer one's.

So pinfollow binds no responder at all (``MachineAddresses = {}``) and runs one
:class:`DiscoveryRelay` per process instead: a socket on ``127.0.0.1:16571`` that passes
every stream query it gets to the unicast service port range on ``127.0.0.1``, where each
outlet of this machine answers the resolver itself. Whichever process's relay receives the
query, every stream of the machine answers; nothing answers a query from another machine.
pinfollow's own resolvers ask the local service ports directly (``KnownPeers =
{127.0.0.1}``). liblsl binds its data (TCP) and time (UDP) service sockets to the wildcard
address whatever the settings: a program on another machine finds them only when it is
told this machine's address (its ``KnownPeers``). A lab streaming between machines sets
``LSLAPICFG`` to a file of its own; pinfollow then changes nothing and runs no relay.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from typing import Any

from ..errors import PinfollowError

#: liblsl's ports (its defaults; pinfollow's settings keep them).
MULTICAST_PORT = 16571
BASE_PORT = 16572
PORT_RANGE = 32
#: pinfollow's liblsl settings when ``LSLAPICFG`` is not set (see the module's docstring).
LSL_CONFIG = (
    "[log]\nlevel = -3\n"
    "[multicast]\nResolveScope = machine\nMachineAddresses = {}\nListenAddress = 127.0.0.1\n"
    "[lab]\nKnownPeers = {127.0.0.1}\n"
)
#: Queries the relay passes on per second at most (a flood is dropped, not amplified).
RELAY_MAX_PER_S = 100
#: How often the relay's thread looks at its stop flag [s].
RELAY_POLL_S = 0.2

_lock = threading.Lock()
_configured = False
_relay: DiscoveryRelay | None = None


def lsl_library() -> Any:
    """``pylsl``, configured once per process with :data:`LSL_CONFIG` (unless ``LSLAPICFG``).

    Raises:
        PinfollowError: pylsl is missing (the extra ``lsl``).
    """
    try:
        import pylsl
    except (ImportError, RuntimeError, OSError) as exc:
        raise PinfollowError(
            f"LSL needs pylsl ({exc}); install it with: pip install 'pinfollow[lsl]'"
        ) from None
    global _configured
    with _lock:
        if not _configured and "LSLAPICFG" not in os.environ:
            pylsl.util.set_config_content(LSL_CONFIG)
        _configured = True
    return pylsl


def ensure_relay() -> DiscoveryRelay | None:
    """Start this process's discovery relay once (none when ``LSLAPICFG`` is set).

    Call it when a process publishes its first outlet. Returns the relay, or ``None`` when
    the user's own liblsl settings are in force.
    """
    global _relay
    if "LSLAPICFG" in os.environ:
        return None
    with _lock:
        if _relay is None or not _relay.alive:
            _relay = DiscoveryRelay()
            _relay.start()
        return _relay


class DiscoveryRelay:
    """Passes stream queries sent to ``127.0.0.1:16571`` to every local outlet's service port.

    An outlet answers a query ``LSL:shortinfo`` on its service port to the sender's address
    (here ``127.0.0.1``) at the return port the query names, so the resolver that asked
    gets the answers of all streams of this machine. Only queries are passed on, at most
    :data:`RELAY_MAX_PER_S` per second, and only to ``127.0.0.1``.

    Args:
        host: The loopback address to listen on and pass to.
        port: The multicast port liblsl's resolvers query.
        base_port: First service port.
        port_range: Number of service ports.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = MULTICAST_PORT,
        base_port: int = BASE_PORT,
        port_range: int = PORT_RANGE,
    ):
        self.host = host
        self.targets = [(host, p) for p in range(base_port, base_port + port_range)]
        self.listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # as liblsl's own responders: several processes may hold the port
        self.listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.listen.bind((host, port))
        except OSError as exc:
            self.listen.close()
            raise PinfollowError(
                f"LSL discovery relay: cannot bind {host}:{port} ({exc})"
            ) from None
        self.listen.settimeout(RELAY_POLL_S)
        self.send = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.send.bind((host, 0))
        self.relayed = 0
        self.dropped = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lsl-relay", daemon=True)

    @property
    def alive(self) -> bool:
        """The relay's thread runs."""
        return self._thread.is_alive()

    def start(self) -> None:
        """Start passing queries on (a daemon thread)."""
        self._thread.start()

    def close(self) -> None:
        """Stop and close the sockets."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2 * RELAY_POLL_S + 1.0)
        self.listen.close()
        self.send.close()

    def _run(self) -> None:
        window, count = time.monotonic(), 0
        while not self._stop.is_set():
            try:
                data, _ = self.listen.recvfrom(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data.startswith(b"LSL:shortinfo"):
                continue
            now = time.monotonic()
            if now - window >= 1.0:
                window, count = now, 0
            count += 1
            if count > RELAY_MAX_PER_S:
                self.dropped += 1
                continue
            for target in self.targets:
                try:
                    self.send.sendto(data, target)
                except OSError:
                    pass
            self.relayed += 1
