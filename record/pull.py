"""`hexwire record pull`: the recordings of the robot's own recorder to this machine, over zenoh,
through the edge's router with this machine's certificate (no ssh; the operator role may ask:
hexwire/roles.py): the closed files a recorder with --serve lists (serve.py).

For each file it lists, what is here decides (`plan`): a copy with its size is kept if its sha256
is the recorder's; a shorter one (a pull cut short, a truncated copy) is completed from where it
ends; anything else is fetched from the start. The bytes go to NAME.part, chunk by chunk (at most
keys.json recording.pull_chunk_max_bytes each, asked at zenoh's background priority so that the
robot's own messages go first on the link), and only once the whole hashes to the recorder's
sha256 is NAME.part renamed NAME: a file under its own name is always whole. A pull cut short
resumes from NAME.part; a continued file that does not hash right is fetched once more from the
start. A name the recorder lists that is not one of a recorder's own is refused, so nothing is
written outside --out."""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import zenoh

from hexwire import schemas
from hexwire.record.ownfiles import is_own_name
from hexwire.record.serve import CHUNK_MAX_BYTES

PART_SUFFIX = ".part"
ASK_TRIES = 3          # a chunk asked again after a get that timed out without a reply
ASK_TIMEOUT_S = 10.0


class PullError(RuntimeError):
    """The pull of one file, or of all, failed; the message says what and where."""


def plan(remote_size: int, local_size: int | None, part_size: int | None) -> str:
    """What to do with one listed file given what is here (None: no such file): "check" (NAME has
    the recorder's size: kept if its sha256 is right, else fetched), "complete" (NAME is shorter:
    continued), "resume" (NAME.part is no longer than the file: continued), "fetch" (from 0)."""
    if local_size is not None:
        if local_size == remote_size:
            return "check"
        return "complete" if local_size < remote_size else "fetch"
    if part_size is not None and part_size <= remote_size:
        return "resume"
    return "fetch"


def _size(path: Path) -> int | None:
    try:
        return path.stat().st_size if path.is_file() else None
    except OSError:
        return None


def _sha256(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class Puller:
    def __init__(self, session, robot: str, out: str | Path, say, timeout_s: float = ASK_TIMEOUT_S):
        self._session = session
        self._list_key = schemas.key("recordings_list", robot)
        self._file_key = schemas.key("recordings_file", robot)
        self.out = Path(out)
        self._say = say
        self._timeout_s = timeout_s
        self._chunk = CHUNK_MAX_BYTES

    def _get(self, selector) -> list:
        return list(self._session.get(selector, timeout=self._timeout_s, priority=zenoh.Priority.BACKGROUND,
                                      target=zenoh.QueryTarget.ALL, consolidation=zenoh.ConsolidationMode.NONE))

    def listing(self) -> dict:
        """The recorder's list, checked: its schema, one recorder only, names of its own."""
        replies = self._get(self._list_key)
        oks = [r.ok for r in replies if r.ok is not None]
        if not oks:
            errs = [r.err.payload.to_string() for r in replies if r.err is not None]
            raise PullError(f"no recorder answered on {self._list_key} in {self._timeout_s:g} s"
                            + (f" ({'; '.join(errs)})" if errs else "") + ": is a recorder with --serve running on "
                            "the robot, and may this certificate ask (the operator role)?")
        if len(oks) > 1:
            raise PullError(f"{len(oks)} recorders answered on {self._list_key}: only one may serve a robot's files "
                            "(--serve on the robot's recorder alone)")
        try:
            message = schemas.validate("recordings_list", json.loads(oks[0].payload.to_bytes()))
        except (ValueError, schemas.MessageError) as exc:
            raise PullError(f"the recorder's answer on {self._list_key} is not a recordings list: {exc}") from None
        bad = [f["name"] for f in message["files"] if not is_own_name(f["name"])]
        if bad:
            raise PullError(f"the recorder lists names that are not a recorder's own: {bad[:3]}")
        self._chunk = min(CHUNK_MAX_BYTES, message["chunk_max_bytes"])
        return message

    def _read(self, name: str, offset: int, n: int) -> bytes:
        selector = zenoh.Selector(self._file_key, {"name": name, "offset": str(offset), "length": str(n)})
        for _ in range(ASK_TRIES):
            for r in self._get(selector):
                if r.err is not None:
                    raise PullError(f"{name}: the recorder refused it at offset {offset}: {r.err.payload.to_string()}")
                data = r.ok.payload.to_bytes()
                if not data or len(data) > n:
                    raise PullError(f"{name}: the recorder sent {len(data)} bytes at offset {offset} where {n} were "
                                    "asked for (has the file changed?)")
                return data
        raise PullError(f"{name}: no answer at offset {offset} in {ASK_TRIES} tries of {self._timeout_s:g} s")

    def _fill(self, name: str, size: int, part: Path, offset: int) -> str:
        """NAME.part from `offset` to `size` (its first `offset` bytes kept); its sha256."""
        h = hashlib.sha256()
        with open(part, "r+b" if part.exists() else "w+b") as f:
            f.truncate(offset)
            while chunk := f.read(1 << 20):
                h.update(chunk)
            while offset < size:
                data = self._read(name, offset, min(self._chunk, size - offset))
                f.write(data)
                h.update(data)
                offset += len(data)
            f.flush()
            os.fsync(f.fileno())
        return h.hexdigest()

    def pull_file(self, entry: dict) -> tuple[str, int]:
        """One listed file: what was done ("have", "fetched", "completed", "resumed") and the bytes
        fetched."""
        name, size, sha = entry["name"], entry["size"], entry["sha256"]
        final, part = self.out / name, self.out / (name + PART_SUFFIX)
        action = plan(size, _size(final), _size(part))
        if action == "check":
            if _sha256(final) == sha:
                return "have", 0
            self._say(f"{final}: its sha256 is not the recorder's: fetched again")
            action = "fetch"
        if action == "complete":
            os.replace(final, part)
        offset = 0 if action == "fetch" else _size(part) or 0
        got = self._fill(name, size, part, offset)
        fetched = size - offset
        if got != sha and offset:
            self._say(f"{name}: the first {offset} bytes here are not the recorder's: fetched again from the start")
            got, fetched = self._fill(name, size, part, 0), fetched + size
            action = "fetch"
        if got != sha:
            part.unlink(missing_ok=True)
            raise PullError(f"{name}: sha256 {got} of the bytes received, the recorder says {sha}")
        os.replace(part, final)
        _fsync_dir(self.out)
        return {"fetch": "fetched", "complete": "completed", "resume": "resumed"}[action], fetched

    def run(self) -> dict:
        """Every file the recorder lists; a summary of what was done."""
        start = time.monotonic()
        message = self.listing()
        self.out.mkdir(parents=True, exist_ok=True)
        done: dict[str, list[str]] = {"have": [], "fetched": [], "completed": [], "resumed": []}
        failed, total = [], 0
        for entry in message["files"]:
            try:
                what, n = self.pull_file(entry)
            except PullError as exc:
                self._say(str(exc))
                failed.append(entry["name"])
                continue
            except OSError as exc:
                self._say(f"{self.out / entry['name']}: {exc.strerror or exc}")
                failed.append(entry["name"])
                continue
            done[what].append(entry["name"])
            total += n
            if what != "have":
                self._say(f"{what} {entry['name']} ({entry['size']} bytes, {n} of them now; sha256 checked)")
        return {"out": str(self.out), "listed": len(message["files"]), **{k: len(v) for k, v in done.items()},
                "failed": failed, "bytes": total, "seconds": round(time.monotonic() - start, 3),
                "open_on_robot": message["open"], "unfinished_on_robot": message["unfinished"]}
