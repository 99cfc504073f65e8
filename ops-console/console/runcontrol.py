"""The line between the console and `hexwire run`: a Unix socket in the run's private folder
(`hexwire console --run-control PATH`), one JSON object per line each way, one request per
connection.

Requests: {"op": "status"} answers {"robots": [{"robot", "state", "run", "out_s", "collisions",
"path_m", "why"}], "restarts": [...]}, state "running", "out" (the robot left the maze; the
stack stays up), "restarting" or "failed"; {"op": "new_run", "robot": ID} starts that robot's run
again and answers {"ok": true} at once (the status then says "restarting", then "running") or
{"error": why}. The supervisor serves it (hexwire.ops.run), the console asks (server.py)."""

from __future__ import annotations

import json
import os
import socket
import threading

MAX_LINE = 64 * 1024
ASK_TIMEOUT_S = 2.0


class RunControlError(RuntimeError):
    """No answer from `hexwire run`, or one that is not a JSON object; the text says which."""


def _read_line(sock: socket.socket) -> bytes:
    buf = b""
    while not buf.endswith(b"\n"):
        chunk = sock.recv(4096)
        if not chunk:
            break
        buf += chunk
        if len(buf) > MAX_LINE:
            raise ValueError(f"a line longer than {MAX_LINE} bytes")
    return buf


def ask(path: str, request: dict, timeout_s: float = ASK_TIMEOUT_S) -> dict:
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(timeout_s)
            s.connect(path)
            s.sendall(json.dumps(request).encode() + b"\n")
            line = _read_line(s)
    except (OSError, ValueError) as exc:
        raise RunControlError(f"hexwire run does not answer on {path}: {exc}") from None
    try:
        answer = json.loads(line)
    except ValueError:
        raise RunControlError(f"hexwire run answered {line[:80]!r}, not JSON") from None
    if not isinstance(answer, dict):
        raise RunControlError(f"hexwire run answered {type(answer).__name__}, not an object")
    return answer


class RunControlServer:
    """Serves `handle(request) -> answer` on a Unix socket at `path` (mode 0600), one thread."""

    def __init__(self, path: str, handle):
        self.path = path
        self._handle = handle
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.bind(path)
        os.chmod(path, 0o600)
        self._sock.listen(8)
        self._sock.settimeout(0.2)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="run-control", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            with conn:
                conn.settimeout(ASK_TIMEOUT_S)
                try:
                    request = json.loads(_read_line(conn))
                    answer = self._handle(request) if isinstance(request, dict) else {"error": "send a JSON object"}
                except ValueError as exc:
                    answer = {"error": f"not a request: {exc}"}
                except Exception as exc:  # noqa: BLE001 - the supervisor must answer, whatever failed
                    answer = {"error": f"{type(exc).__name__}: {exc}"}
                try:
                    conn.sendall(json.dumps(answer).encode() + b"\n")
                except OSError:
                    pass

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self._sock.close()
        try:
            os.unlink(self.path)
        except OSError:
            pass
