"""Toxiproxy, the link rig's fault proxy: the server `make setup` builds into build/toxiproxy/, run
as a child, and its HTTP API (github.com/Shopify/toxiproxy, README "HTTP API") through urllib.

A proxy listens on one address and forwards each TCP connection to its upstream; toxics act on
the chunks of one direction each (`upstream`: client to server, `downstream`: back). What the
rig uses of them, as toxiproxy v2.11.0's source does it (toxics/*.go, link.go):
- `latency` holds each chunk until latency +- jitter after it was read, in order (a chunk never
  overtakes the one before). Updated or removed, it lets the chunk it holds go at once and what
  waited behind it follows: nothing is dropped. A very large latency is therefore a stall, bytes
  held as TCP holds them over a dead WiFi link. Its queue is 1024 chunks of up to 32 KB, so at
  the stack's few tens of KB/s the proxy holds a whole stall itself, as the kernel's socket
  buffers (up to 4 MB) would over a dead WiFi link; the sender sees no back-pressure either way.
- `bandwidth` passes `rate` KB/s (1000 bytes per ms), and flushes what it holds when removed.
- `timeout` (not used) drops every byte while it stands, which cuts a TCP stream mid-frame.
- Disabling a proxy closes its listener and every connection through it; a new connection is then
  refused until it is enabled again."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from pathlib import Path

from . import children

REPO = Path(__file__).resolve().parents[2]
VERSION = "v2.11.0"  # the Makefile's TOXIPROXY_VERSION
BINARY = REPO / "build" / "toxiproxy" / VERSION / "toxiproxy-server"


class ToxiproxyError(RuntimeError):
    pass


class Api:
    """The HTTP API of one toxiproxy server."""

    def __init__(self, base: str):
        self.base = base.rstrip("/")

    def call(self, method: str, path: str, body: dict | None = None, timeout: float = 10.0):
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                text = r.read().decode()
        except urllib.error.HTTPError as exc:
            raise ToxiproxyError(f"toxiproxy {method} {path}: HTTP {exc.code}: {exc.read().decode().strip()}") from None
        return json.loads(text) if text.strip() else None

    def version(self) -> str:
        req = urllib.request.Request(self.base + "/version")
        with urllib.request.urlopen(req, timeout=2) as r:
            return r.read().decode().strip()

    def create(self, name: str, listen: str, upstream: str) -> Proxy:
        self.call("POST", "/proxies", {"name": name, "listen": listen, "upstream": upstream, "enabled": True})
        return Proxy(self, name)


class Proxy:
    def __init__(self, api: Api, name: str):
        self.api, self.name = api, name

    def add_toxic(self, name: str, kind: str, stream: str, **attributes) -> None:
        if stream not in ("upstream", "downstream"):
            raise ValueError(f"toxic stream {stream!r}: upstream or downstream")
        self.api.call("POST", f"/proxies/{self.name}/toxics",
                      {"name": name, "type": kind, "stream": stream, "toxicity": 1.0, "attributes": attributes})

    def update_toxic(self, name: str, **attributes) -> None:
        self.api.call("POST", f"/proxies/{self.name}/toxics/{name}", {"attributes": attributes})

    def remove_toxic(self, name: str) -> None:
        self.api.call("DELETE", f"/proxies/{self.name}/toxics/{name}")

    def toxics(self) -> list[dict]:
        return self.api.call("GET", f"/proxies/{self.name}/toxics")

    def set_enabled(self, enabled: bool) -> None:
        self.api.call("POST", f"/proxies/{self.name}", {"enabled": enabled})

    def show(self) -> dict:
        return self.api.call("GET", f"/proxies/{self.name}")


class Server:
    """`toxiproxy-server` on HOST:PORT for its API, logging to LOG."""

    def __init__(self, host: str, port: int, log: Path, prefix: list[str] | None = None):
        if not BINARY.exists():
            raise ToxiproxyError(f"{BINARY} is missing: run `make setup` (it builds toxiproxy {VERSION})")
        self.proc = children.start([*(prefix or []), str(BINARY), "-host", host, "-port", str(port)], log)
        self.api = Api(f"http://{host}:{port}")
        deadline = time.monotonic() + 15
        while True:
            try:
                self.api.version()
                return
            except OSError:
                if self.proc.poll() is not None or time.monotonic() > deadline:
                    self.close()
                    raise ToxiproxyError(f"toxiproxy did not answer on {host}:{port}: "
                                         f"{children.tail(self.proc, 800)}") from None
                time.sleep(0.05)

    def close(self) -> None:
        children.stop(self.proc)
