"""The console's Replay view: the recordings of one folder and of its live recordings (`hexwire
run`'s, listed as live/NAME.mcap), and one of them as the timeline the page plays (GET /api/recordings, GET /api/replay?file=NAME). The brain's outputs are recomputed
by the replay core (hexwire.brain.replay, the brain's pure core over the recorded inputs) and
shown beside the recorded ones with every divergence. A document is bounded: each series is
decimated to MAX_SAMPLES, the divergences listed are at most MAX_DIVERGENCES (all are counted);
loading is deterministic and cached per file (mtime, size)."""

from __future__ import annotations

import json
import re
import threading
from pathlib import Path

from mcap.reader import make_reader

from hexwire import schemas
from hexwire.brain import replay
from hexwire.record.recording import RecordingError, load
from hexwire.maze import MAZES_DIR
from hexwire.maze import load as load_maze

MAX_SAMPLES = 2000        # per series sent to the page
MAX_DIVERGENCES = 500     # listed (all are counted)
MAX_CACHED = 8           # files kept computed
MAX_FILE_BYTES = 200 * 1024 * 1024
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,120}\.mcap")
RANGE_FIELDS = ("ir_down", "ir_fl", "ir_bl", "ir_fr", "ir_br", "lidar")


class ReplayError(ValueError):
    """A file the Replay view refuses: status (400, 404, 422) and the reason."""

    def __init__(self, status: int, reason: str):
        self.status = status
        super().__init__(reason)


def _decimate(items: list) -> list:
    if len(items) <= MAX_SAMPLES:
        return items
    step = len(items) / MAX_SAMPLES
    return [items[int(k * step)] for k in range(MAX_SAMPLES - 1)] + [items[-1]]


def _pick(msg: dict, fields) -> dict:
    return {f: msg.get(f) for f in fields}


SHOWN = {  # the fields of each message the page shows
    "sensor_ranges": RANGE_FIELDS,
    "sensor_ground": ("height_m", "ahead_m", "unit"),
    "sim_truth": ("x", "y", "heading", "collisions", "exited"),
    "brain_regulation": ("offset_m", "heading_rad", "offset_terms", "heading_terms", "command"),
    "brain_decision": ("decision", "reason", "tile", "facing"),
    "cmd_walk": ("x", "y", "rotation", "source"),
    "cmd_obstacle_gait": ("engaged", "source"),
    "mode": ("auto", "stopped", "reason", "obstacle_gait"),
}


LIVE = "live/"


class Recordings:
    def __init__(self, folder: str | Path, live: str | Path | None = None):
        self.folder = Path(folder)
        self.live = Path(live) if live is not None else self.folder / "live"
        self._cache: dict[str, tuple[tuple[int, int], dict]] = {}
        self._lock = threading.Lock()

    def _path(self, name: str) -> Path:
        if not isinstance(name, str) or not name:
            raise ReplayError(400, "name a recording: file=NAME.mcap")
        folder, given = self.folder, name
        if name.startswith(LIVE):
            folder, name = self.live, name[len(LIVE):]
        if "/" in name or "\\" in name or name.startswith(".") or ".." in name:
            raise ReplayError(400, f"{given[:80]!r}: only the name of a recording in {self.folder} or live/NAME.mcap "
                              f"(no other folder, no '..')")
        if not name.endswith(".mcap"):
            raise ReplayError(400, f"{name[:80]!r}: not an MCAP recording (the name ends with .mcap)")
        if not _NAME.fullmatch(name):
            raise ReplayError(400, f"{name[:80]!r}: letters, digits, '.', '_' and '-' only")
        path = folder / name
        if not path.is_file() or path.resolve().parent != folder.resolve():
            raise ReplayError(404, f"{name}: no such recording in {folder}")
        return path

    def listing(self) -> list[dict]:
        out = []
        for prefix, folder in (("", self.folder), (LIVE, self.live)):
            if folder.is_dir():
                out += self._listing(folder, prefix)
        return out

    @staticmethod
    def _listing(folder: Path, prefix: str) -> list[dict]:
        out = []
        for p in sorted(folder.glob("*.mcap"), reverse=bool(prefix)):  # live: the newest first
            if not _NAME.fullmatch(p.name) or not p.is_file():
                continue
            entry = {"name": prefix + p.name, "size": p.stat().st_size, "duration_s": None, "robot": None, "maze": None}
            try:
                entry.update(_summary(p))
            except Exception as exc:  # noqa: BLE001 - mcap raises several types for a damaged file
                entry["error"] = f"not a readable MCAP file ({type(exc).__name__})"
            out.append(entry)
        return out

    def load(self, name: str) -> dict:
        path = self._path(name)
        st = path.stat()
        if st.st_size > MAX_FILE_BYTES:
            raise ReplayError(422, f"{name}: {st.st_size} bytes, more than the {MAX_FILE_BYTES} the console replays")
        stamp = (st.st_mtime_ns, st.st_size)
        with self._lock:
            hit = self._cache.get(name)
            if hit and hit[0] == stamp:
                return hit[1]
            try:
                doc = self._build(path)
                doc["file"] = name   # live/NAME.mcap for a live one
            except RecordingError as exc:
                raise ReplayError(422, str(exc).replace(str(path), name)) from None
            if len(self._cache) >= MAX_CACHED:
                self._cache.pop(next(iter(self._cache)))  # the oldest
            self._cache[name] = (stamp, doc)
            return doc

    def _build(self, path: Path) -> dict:
        recording = load(str(path))
        if not recording.records:
            raise RecordingError(f"{path}: no hexwire messages in it")
        robot = recording.robot
        start = recording.records[0].log_time_ns
        t = lambda ns: round((ns - start) / 1e9, 4)  # noqa: E731
        recorded: dict[str, list] = {n: [] for n in SHOWN}
        for r in recording.records:
            if r.message is None or r.name not in SHOWN or (robot and r.robot != robot):
                continue
            if r.name in replay.SOURCED and not replay.is_brain_output(r):
                continue
            recorded[r.name].append([t(r.log_time_ns), _pick(r.message, SHOWN[r.name])])
        result = replay.run(recording)
        recomputed: dict[str, list] = {n: [] for n in replay.OUTPUTS}
        for ns, name, msg in result.produced:
            recomputed[name].append([t(ns), _pick(msg, SHOWN[name])])
        divergences = [{"t": t(d.log_time_ns), "key": d.key, "output": _output(d.key), "index": d.index,
                        "recorded": json.loads(d.expected) if d.expected else None,
                        "recomputed": json.loads(d.got) if d.got else None}
                       for d in sorted(result.divergences, key=lambda d: (d.log_time_ns, d.key, d.index))]
        maze_name = recording.metadata.get("hexwire", {}).get("maze")
        return {
            "file": path.name, "robot": robot, "maze_name": maze_name, "maze": _maze(maze_name),
            "duration_s": t(recording.records[-1].log_time_ns), "start_log_time_ns": start,
            "series": {n: _decimate(v) for n, v in recorded.items()},
            "recomputed": {n: _decimate(v) for n, v in recomputed.items()},
            "counts": {"recorded": {n: len(v) for n, v in recorded.items()},
                       "recomputed": {n: len(v) for n, v in recomputed.items()}},
            "compared": result.compared, "inputs": result.inputs,
            "divergence_count": len(divergences), "divergences": divergences[:MAX_DIVERGENCES],
            "max_samples": MAX_SAMPLES,
        }


def _summary(path: Path) -> dict:
    """Duration, robot and maze from the file's summary and metadata, without reading its messages."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            return {"error": "the file has no summary: it was never finished (hexwire record --recover)"}
        meta = next((dict(m.metadata) for m in reader.iter_metadata() if m.name == "hexwire"), {})
        st = summary.statistics
        return {"duration_s": round((st.message_end_time - st.message_start_time) / 1e9, 4),
                "robot": meta.get("robot"), "maze": meta.get("maze")}


def _output(key: str) -> str:
    found = schemas.match_key(key)
    return found[0]["name"] if found else key


def _maze(name: str | None) -> dict | None:
    """The maze's walls as the page draws them, when the recording names a maze hexwire ships."""
    if not name or not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", name):
        return None
    path = Path(MAZES_DIR) / f"{name}.maze"
    if not path.is_file():
        return None
    try:
        m = load_maze(str(path))
    except (OSError, ValueError):
        return None
    return {"name": m.name, "tile": m.tile, "width": m.width, "height": m.height,
            "segments": [list(s) for s in m.segments]}
