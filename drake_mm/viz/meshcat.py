"""Starting Meshcat safely: localhost by default, a busy port falls back to the next free one.

Drake's Meshcat (1.58) raises a bare ``RuntimeError("Meshcat failed to open a websocket port.")``
when the requested port is taken or the host cannot be bound, and scans 7000-7999 only when no
port is given. `start_meshcat` adds the fallback for a requested port and one-line errors.
"""

import contextlib
import errno
import ipaddress
import logging
import socket
import sys

from drake_mm.io.errors import InputError

ALL_INTERFACES = "*"            # Drake's spelling; "0.0.0.0" (IPv4 only) and "::" work too
PORT_ATTEMPTS = 100             # N, N+1, ..., N+99


class MeshcatStartError(InputError):
    """Meshcat could not start on the requested host/port (cli.main reports it with exit status 2)."""


def is_loopback(host: str) -> bool:
    """True if `host` is reachable only from this machine (localhost, 127.x.x.x, ::1)."""
    if host in ("localhost", "localhost.localdomain", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _python_bind_host(host: str) -> str:
    return "" if host in ("*", "") else host


def _check_host(host: str) -> None:
    if host in ("*", ""):
        return
    try:
        socket.getaddrinfo(host, None)
    except socket.gaierror as e:
        raise MeshcatStartError("--meshcat-host", "", f"cannot resolve {host!r} ({e.strerror})") from None


def _port_in_use(host: str, port: int) -> bool:
    """Whether (host, port) is busy; raises MeshcatStartError if the host itself cannot be bound."""
    bind_host = _python_bind_host(host)
    family = socket.AF_INET6 if ":" in bind_host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((bind_host, port))
        except OSError as e:
            if e.errno == errno.EADDRINUSE:
                return True
            raise MeshcatStartError("--meshcat-host", "", f"cannot listen on {host!r}: {e.strerror}") from None
    return False


@contextlib.contextmanager
def _quiet_drake_info(quiet: bool):
    """Hides Drake's "Meshcat listening for connections at ..." INFO line (for a Meshcat nobody watches)."""
    logger = logging.getLogger("drake")
    old = logger.level
    if quiet:
        logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        if quiet:
            logger.setLevel(old)


def start_meshcat(host: str = "localhost", port: int | None = None, open_to_network: bool = False,
                  quiet: bool = False, stderr=None):
    """Starts a `pydrake.geometry.Meshcat` server.

    Args:
        host: the interface to listen on; "localhost" (default) is reachable from this machine only.
        port: the http port. None: Drake takes the first free port from 7000. 0: an ephemeral port.
            N: N if free, else the next free one of N+1 ... N+99, saying so on stderr.
        open_to_network: listen on all interfaces (overrides `host`).
        quiet: hide Drake's "listening" INFO line (for an internal, recording-only Meshcat).
        stderr: where the one-line notices go (default sys.stderr).

    Raises:
        MeshcatStartError (an InputError) with a one-line message if no port can be opened.
    """
    from pydrake.geometry import Meshcat, MeshcatParams

    err = stderr if stderr is not None else sys.stderr
    if open_to_network:
        host = ALL_INTERFACES
    host = host.strip() or "localhost"
    if port is not None and not (port == 0 or 1024 <= port <= 65535):
        raise MeshcatStartError("--meshcat-port", "", f"{port} is not 0 or a port in 1024..65535")
    _check_host(host)
    candidates = [None] if port is None else [0] if port == 0 else \
        list(range(port, min(port + PORT_ATTEMPTS, 65536)))
    meshcat = None
    with _quiet_drake_info(quiet):
        for candidate in candidates:
            params = MeshcatParams(host=host)
            if candidate is not None:
                params.port = candidate
            try:
                meshcat = Meshcat(params)
                break
            except RuntimeError:
                if candidate is None or candidate == 0 or not _port_in_use(host, candidate):
                    # Not a busy port (Drake gives no reason): report it rather than scanning on.
                    where = f"port {candidate}" if candidate else "any port"
                    raise MeshcatStartError("--meshcat-host", "", f"Meshcat failed to listen on {host!r}, "
                                                                  f"{where}") from None
    if meshcat is None:
        raise MeshcatStartError("--meshcat-port", "", f"ports {candidates[0]}..{candidates[-1]} are all busy; "
                                                      f"choose another --meshcat-port (or 0 for any free one)")
    if port not in (None, 0) and meshcat.port() != port:
        print(f"drake-mm: port {port} is busy; Meshcat is on port {meshcat.port()}", file=err, flush=True)
    if not is_loopback(host):
        shown = "all interfaces" if host in ("*", "0.0.0.0", "::") else host
        print(f"drake-mm: warning: Meshcat listens on {shown} (port {meshcat.port()}); anyone on the network "
              f"can connect, view and control it (use the default --meshcat-host localhost to prevent this)",
              file=err, flush=True)
    return meshcat


def network_url(meshcat) -> str:
    """The URL another machine would use (this machine's hostname instead of localhost)."""
    return f"http://{socket.gethostname()}:{meshcat.port()}"


def start_recording_meshcat():
    """A Meshcat nobody watches, to record a replay.html: localhost, an ephemeral port, no
    "listening" line."""
    return start_meshcat(host="localhost", port=0, quiet=True)


def start_live_meshcat(host: str = "localhost", port: int | None = None, open_to_network: bool = False,
                       stderr=None):
    """start_meshcat for a live viewer, saying on stderr where to open it (and, when it listens
    beyond this machine, the URL other machines use)."""
    meshcat = start_meshcat(host=host, port=port, open_to_network=open_to_network, stderr=stderr)
    extra = "" if is_loopback(host) and not open_to_network else f" (from other machines: {network_url(meshcat)})"
    print(f"drake-mm: Meshcat is live at {meshcat.web_url()}{extra}", file=stderr if stderr is not None else sys.stderr,
          flush=True)
    return meshcat

