"""Meshcat in the real world: localhost by default, busy ports, an offline replay.html.

Real Drake Meshcat servers, on loopback only (the one open to "the network" runs inside a private
network namespace that has nothing but loopback).
"""

import contextlib
import dataclasses
import html.parser
import io
import logging
import os
import re
import shutil
import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from drake_mm.viz import meshcat as meshcat_setup
from drake_mm.cli.app import main
from drake_mm.viz.meshcat import MeshcatStartError, start_meshcat
from drake_mm.io.errors import InputError

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
UNSHARE = shutil.which("unshare")


def _tcp_tables() -> str:
    return "".join(p.read_text() for p in (Path("/proc/net/tcp"), Path("/proc/net/tcp6")) if p.exists())


def _listening_addresses(port: int, tables: str | None = None) -> set[str]:
    """The local addresses the kernel has a TCP listener on for `port` (from /proc/net/tcp{,6})."""
    found = set()
    for line in (tables if tables is not None else _tcp_tables()).splitlines():
        fields = line.split()
        if len(fields) > 3 and ":" in fields[1] and fields[0].endswith(":"):
            width = len(fields[1].split(":")[0])
            addr, hexport = fields[1].split(":")
            if int(hexport, 16) == port and fields[3] == "0A":   # 0A: LISTEN
                raw = bytes.fromhex(addr)
                if width == 8:
                    found.add(socket.inet_ntop(socket.AF_INET, raw[::-1]))
                else:   # four little-endian 32-bit words
                    raw = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
                    found.add(socket.inet_ntop(socket.AF_INET6, raw))
    return found


def _http_get(port: int, host: str = "localhost") -> str:
    with urllib.request.urlopen(f"http://{host}:{port}/", timeout=3) as response:
        assert response.status == 200
        return response.read().decode("utf-8", "replace")


@contextlib.contextmanager
def _busy_port(port: int = 0):
    """A plain listening socket on 127.0.0.1 (port 0: an ephemeral one); yields its port."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        s.bind(("127.0.0.1", port))
        s.listen()
        yield s.getsockname()[1]
    finally:
        s.close()


def _free_run(length: int) -> int:
    """The first of `length` consecutive ports that are free on 127.0.0.1 right now."""
    for base in range(20000, 30000, length + 7):
        ok = True
        for p in range(base, base + length):
            with socket.socket() as s:
                try:
                    s.bind(("127.0.0.1", p))
                except OSError:
                    ok = False
                    break
        if ok:
            return base
    pytest.fail("no run of free ports found")


# ---------------------------------------------------------------------------------------------- host


def test_default_binds_to_localhost_only(capsys):
    meshcat = start_meshcat()
    try:
        port = meshcat.port()
        assert re.fullmatch(rf"http://localhost:{port}", meshcat.web_url())
        assert "meshcat" in _http_get(port, "127.0.0.1").lower()
        if Path("/proc/net/tcp").exists():
            assert _listening_addresses(port) == {"127.0.0.1"}   # not 0.0.0.0, not ::
        assert "warning" not in capsys.readouterr().err
    finally:
        del meshcat


def test_is_loopback():
    for host in ("localhost", "127.0.0.1", "127.0.0.2", "::1"):
        assert meshcat_setup.is_loopback(host), host
    for host in ("*", "0.0.0.0", "::", "192.168.1.10", "example.org"):
        assert not meshcat_setup.is_loopback(host), host


@pytest.mark.skipif(UNSHARE is None, reason="needs unshare(1) for a private network namespace")
def test_open_to_network_warns_and_listens_on_all_interfaces():
    # Inside `unshare -n` "all interfaces" is a lone loopback device: nothing outside can reach it.
    code = ("import pathlib; from drake_mm.viz.meshcat import start_meshcat; "
            "m = start_meshcat(open_to_network=True, port=0); print(m.port(), m.web_url()); "
            "print(''.join(pathlib.Path(f'/proc/net/{t}').read_text() for t in ('tcp', 'tcp6')))")
    result = subprocess.run([UNSHARE, "-n", sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, cwd=Path(__file__).parents[1])
    if result.returncode != 0 and "unshare" in result.stderr and "Operation not permitted" in result.stderr:
        pytest.skip("unshare -n is not permitted here")   # a rootless sandbox; the host code path is below
    assert result.returncode == 0, result.stderr
    first, tables = result.stdout.split("\n", 1)
    port, url = first.split()
    assert url == f"http://localhost:{port}"
    assert _listening_addresses(int(port), tables) == {"::"}   # every interface, IPv4 and IPv6
    warnings = [line for line in result.stderr.splitlines() if line.startswith("drake-mm: warning:")]
    assert len(warnings) == 1 and "all interfaces" in warnings[0] and "anyone on the network" in warnings[0]


def test_unresolvable_or_foreign_host_is_a_one_line_error():
    with pytest.raises(MeshcatStartError, match="cannot resolve"):
        start_meshcat(host="no-such-host.invalid")
    with pytest.raises(InputError, match="cannot listen on '192.0.2.1'"):   # TEST-NET-1: never ours
        start_meshcat(host="192.0.2.1", port=_free_run(1))


# ---------------------------------------------------------------------------------------------- port


def test_busy_port_falls_back_to_the_next_free_one(capsys):
    with _busy_port() as busy:                       # a real server occupies the port
        with pytest.raises(OSError):                 # (it accepts but never answers HTTP)
            urllib.request.urlopen(f"http://localhost:{busy}/", timeout=0.3)
        meshcat = start_meshcat(port=busy)
        try:
            moved = meshcat.port()
            assert busy < moved < busy + meshcat_setup.PORT_ATTEMPTS
            err = capsys.readouterr().err.strip().splitlines()
            assert err == [f"drake-mm: port {busy} is busy; Meshcat is on port {moved}"]
            assert meshcat.web_url() == f"http://localhost:{moved}"
            assert "meshcat" in _http_get(moved).lower()
        finally:
            del meshcat


def test_port_held_by_another_meshcat(capsys):
    first = start_meshcat(port=0)
    try:
        second = start_meshcat(port=first.port())
        try:
            assert second.port() != first.port()
            assert f"port {first.port()} is busy; Meshcat is on port {second.port()}" in capsys.readouterr().err
            assert "meshcat" in _http_get(first.port()).lower() and "meshcat" in _http_get(second.port()).lower()
        finally:
            del second
    finally:
        del first


def test_free_requested_port_is_used_silently(capsys):
    port = _free_run(1)
    meshcat = start_meshcat(port=port)
    try:
        assert meshcat.port() == port and capsys.readouterr().err == ""
    finally:
        del meshcat


def test_all_ports_busy_is_exit_status_2_with_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(meshcat_setup, "PORT_ATTEMPTS", 3)   # the bound, not the servers, is shrunk
    base = _free_run(3)
    with _busy_port(base), _busy_port(base + 1), _busy_port(base + 2):
        with pytest.raises(MeshcatStartError, match=rf"ports {base}\.\.{base + 2} are all busy"):
            start_meshcat(port=base)
        code = main(["simulate", "paper_5dof", "--scenario_text", "{duration: 0.05}", "--out",
                     str(tmp_path / "unused"), "--meshcat-port", str(base)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip().count("\n") == 0 and f"ports {base}..{base + 2} are all busy" in err, err
    assert not (tmp_path / "unused").exists()   # failed before simulating


def test_bad_port_number_is_exit_status_2(capsys, tmp_path):
    assert main(["simulate", "paper_5dof", "--out", str(tmp_path), "--meshcat-port", "80"]) == 2
    assert "--meshcat-port: 80 is not 0 or a port in 1024..65535" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- CLI


def test_cli_live_meshcat_prints_its_url(tmp_path, capsys):
    with _busy_port() as busy:
        code = main(["simulate", "paper_5dof", "--scenario_text", "{duration: 0.05}", "--out", str(tmp_path),
                     "--meshcat-port", str(busy)])
    err = capsys.readouterr().err
    assert code == 0
    moved = re.search(rf"port {busy} is busy; Meshcat is on port (\d+)", err)
    assert moved, err
    assert f"drake-mm: Meshcat is live at http://localhost:{moved.group(1)}\n" in err
    assert "warning" not in err and (tmp_path / "replay.html").exists()


def test_no_meshcat_prints_no_url_but_records_the_replay(replay_run):
    assert replay_run.code == 0 and replay_run.replay.stat().st_size > 10000
    assert "http://" not in replay_run.err and "Meshcat is live" not in replay_run.err
    assert "listening for connections" not in replay_run.logged   # Drake's INFO line is hidden too


# ---------------------------------------------------------------------------------------------- replay.html

# Absolute URLs that may appear in Meshcat's bundled viewer, none of which loads in a normal replay.
ALLOWED_URLS = {
    # WebXR controller models: fetched only after entering VR mode.
    "https://cdn.jsdelivr.net/npm/@webxr-input-profiles/assets@1.0/dist/profiles": "VR mode only",
    # The rest are not resource loads: a DOM namespace, a link the VR button shows, text in messages/comments.
    "http://www.w3.org/1999/xhtml": "createElementNS namespace",
    "http://www.w3.org/2000/svg": "createElementNS namespace",
    "https://immersiveweb.dev/": "<a href> of the 'WEBXR NOT AVAILABLE' button",
    "https://developer.mozilla.org/en-US/docs/Web/Security/Secure_Contexts": "text of an error message",
    "https://beej.us/blog/data/javascript-gamepad/": "a source comment",
    # Viewer.connect()'s default; the live page's CONNECTION BLOCK that calls it is cut from StaticHtml.
    "ws://${location.host}": "the live websocket, never opened by a replay",
}


class _ResourceTags(html.parser.HTMLParser):
    """Every src=/href=/srcset=/data= attribute of the markup (not of the scripts' strings)."""

    def __init__(self):
        super().__init__()
        self.refs = []

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("src", "href", "srcset", "data", "poster", "action", "formaction") and value:
                self.refs.append((tag, name, value))


@dataclasses.dataclass
class _ReplayRun:
    code: int      # the exit status
    err: str       # what it printed on stderr
    logged: str    # every log record's message, one a line
    replay: Path


@pytest.fixture(scope="module")
def replay_run(tmp_path_factory) -> _ReplayRun:
    """`drake-mm simulate paper_5dof --no-meshcat` (0.3 s): what it says, what it logs, its replay.html;
    one run for the tests of what --no-meshcat prints and of the replay."""
    out = tmp_path_factory.mktemp("replay")
    records = []
    handler = logging.Handler(logging.DEBUG)
    handler.emit = lambda record: records.append(record.getMessage())
    logging.getLogger().addHandler(handler)
    try:
        with contextlib.redirect_stderr(io.StringIO()) as err:
            code = main(["simulate", "paper_5dof", "--scenario_text", "{duration: 0.3}", "--out", str(out),
                         "--no-meshcat"])
    finally:
        logging.getLogger().removeHandler(handler)
    return _ReplayRun(code, err.getvalue(), "\n".join(records), out / "replay.html")


@pytest.fixture(scope="module")
def replay(replay_run) -> Path:
    assert replay_run.code == 0
    return replay_run.replay


def test_replay_html_is_self_contained(replay):
    text = replay.read_text()
    assert len(text) > 100_000 and "<html" in text.lower()
    tags = _ResourceTags()
    tags.feed(text)
    external = [r for r in tags.refs if re.match(r"\s*(https?:|//|ftp:|ws:|wss:)", r[2], re.I)]
    assert external == [], external
    assert not re.search(r"<script[^>]+src\s*=", text, re.I)
    assert not re.search(r"<link[^>]+rel\s*=\s*['\"]?stylesheet", text, re.I)
    assert not re.search(r"@import|url\(\s*['\"]?(https?:)?//", text, re.I)
    assert "make_connection(" not in text and "CONNECTION BLOCK" not in text   # no live websocket
    urls = set(re.findall(r"""(?:https?|wss?|ftp)://[A-Za-z0-9${][^\s"'`()<>\\]*""", text))
    unknown = {u for u in urls if u.rstrip("/.,;") not in {a.rstrip("/") for a in ALLOWED_URLS}}
    assert unknown == set(), unknown
    # The recording itself is embedded as data: URLs.
    assert text.count('fetch("data:application/octet-binary;base64,') > 10


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium) so the "
                                             "offline rendering of replay.html cannot be checked")
def test_replay_html_renders_offline_in_chromium(replay, tmp_path):
    if UNSHARE is None:
        pytest.fail("unshare(1) is needed to cut chromium off the network")
    shot = tmp_path / "shot.png"
    cmd = [UNSHARE, "-n", CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
           "--enable-unsafe-swiftshader", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
           "--window-size=800,600", "--virtual-time-budget=8000", f"--screenshot={shot}", replay.as_uri()]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=60,
                            env={**os.environ, "HOME": str(tmp_path)})
    assert result.returncode == 0 and shot.exists(), result.stderr[-2000:]
    import matplotlib.image

    image = matplotlib.image.imread(shot)[..., :3]
    assert image.shape[:2] == (600, 800)
    colors = np.unique((image * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colors) > 50, "the page rendered blank"
    red = (image[..., 0] > 0.6) & (image[..., 1] < 0.3) & (image[..., 2] < 0.3)
    assert red.sum() > 200, "the robot (its red base) was not drawn"
