"""Files whole or not at all: JSON and the user's TOML read with one clear line for a damaged file, files
written to a temporary file beside them, fsync'ed and renamed, rows appended with one write each (a torn last
row is cut off by the next read), and the fault hook that fails a chosen write as a full disk would (tests)."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
from pathlib import Path

from binpick.sim.errors import ConfigError, FileFormatError, RunFolderError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


def read_json(path: Path, what: str, expect: type = dict, hint: str = ""):
    """A JSON file binpick wrote: its content, or one line naming the file and what is wrong (corrupt, or not
    the `expect` type `what` is).  hint: what to do, appended."""
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileFormatError(f"{path} is missing{hint}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise FileFormatError(f"{path} is corrupt ({getattr(e, 'msg', 'not text')}){hint}") from None
    if not isinstance(value, expect):
        raise FileFormatError(f"{path} is not {what} (a JSON {expect.__name__} expected){hint}")
    return value


def read_input(path: Path, where: str) -> bytes:
    """The bytes of a file the user gave (a spec, a scene, a parts file), or one line: `where`, then why it
    cannot be read."""
    try:
        return Path(path).read_bytes()
    except OSError as e:
        raise ConfigError(f"{where}: cannot be read ({e.strerror or e})") from None


def parse_toml(raw: bytes | str, where: str) -> dict:
    """TOML text (or its UTF-8 bytes) as a dict, or one line: `where`, then what is wrong."""
    try:
        return tomllib.loads(raw.decode("utf-8") if isinstance(raw, bytes) else raw)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{where}: not TOML ({e})") from None


_write_fault = {"at": 0, "count": 0}  # fault.enospc (tests): which write fails, and how many were made


@contextlib.contextmanager
def write_fault(at: int):
    """Test-only (fault.enospc=K): while this holds, the K-th file write of this process (a row appended or
    a file written, counted from 1) fails half-way with ENOSPC, as on a full disk.  K <= 0 changes nothing.
    Yields the counter ({"at", "count"}: writes made so far)."""
    if at <= 0:
        yield _write_fault
        return
    _write_fault.update(at=at, count=0)
    try:
        yield _write_fault
    finally:
        _write_fault.update(at=0, count=0)


def _write_failing(f, data) -> None:
    """f.write(data), or half of it and then ENOSPC where the write fault says so."""
    if _write_fault["at"] > 0:
        _write_fault["count"] += 1
        if _write_fault["count"] == _write_fault["at"]:
            f.write(data[:len(data) // 2])
            f.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    f.write(data)


def append_row(path: Path, row: dict) -> None:
    """Append one JSON row with a single write, flushed and fsync'ed.  A torn last row (a run killed, or a full
    disk, mid-write) is cut off first; a failed write names the path."""
    line = (json.dumps(row, sort_keys=True) + "\n").encode("utf-8")
    try:
        with open(path, "a+b") as f:
            _cut_torn_row(f)
            _write_failing(f, line)
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        raise OSError(e.errno, f"could not write {path}: {e.strerror}") from None


def _cut_torn_row(f) -> None:
    """Cut a last line without its newline off the file open in f (binary, appending)."""
    size = f.seek(0, os.SEEK_END)
    if size == 0:
        return
    f.seek(size - 1)
    if f.read(1) != b"\n":
        f.seek(0)
        f.truncate(f.read().rfind(b"\n") + 1)


def read_rows(path: Path) -> list[dict]:
    """All complete rows (a torn last line, from a run killed mid-write, is left out; the next append_row cuts
    it off the file: reading never writes)."""
    if not path.exists():
        return []
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    out = []
    for k, line in enumerate(data[:end].decode("utf-8", errors="replace").splitlines(), start=1):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise FileFormatError(f"{path} line {k} is not JSON ({e.msg}); move the damaged file away or use a new "
                                      "--out folder") from None
    return out


def write_bytes_atomic(path: Path, data: bytes, sync: bool = True) -> None:
    """`path` appears whole or not at all: written to a temporary file beside it, fsync'ed (unless not `sync`:
    then whole after a killed process, not after a lost machine), renamed over it.  A failed write (a full disk)
    removes the temporary file and names the path."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            _write_failing(f, data)
            f.flush()
            if sync:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OSError(e.errno, f"could not write {path}: {e.strerror}") from None


def write_text_atomic(path: Path, text: str, sync: bool = True) -> None:
    write_bytes_atomic(path, text.encode("utf-8"), sync)


def write_json_atomic(path: Path, obj, indent: int | None = 2, sync: bool = True) -> None:
    """JSON (keys sorted) to `path`, atomically."""
    write_text_atomic(path, json.dumps(obj, indent=indent, sort_keys=indent is not None) + "\n", sync)


def cache_dir(kind: str) -> Path:
    """binpick's cache folder for one kind of derived file ($BINPICK_CACHE, else $XDG_CACHE_HOME/binpick or
    ~/.cache/binpick, then KIND/): what is there can always be made again from the inputs it is keyed by."""
    root = os.environ.get("BINPICK_CACHE") or os.path.join(os.environ.get("XDG_CACHE_HOME")
                                                           or os.path.expanduser("~/.cache"), "binpick")
    return Path(root) / kind


@contextlib.contextmanager
def run_lock(out: Path):
    """Hold out/run.lock (an OS file lock, released when the process ends however it ends) while a run
    writes into `out`; a second run on the same folder is refused with the first one's pid.  The lock file
    goes when the run ends (so does `out` itself where the run made it and left it empty: a refused run
    leaves nothing behind); a lock file left by a killed run is stale and harmless: nothing holds it."""
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "run.lock"
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise RunFolderError(f"{out} is in use by another binpick run (pid {holder}); wait for it to end or use "
                                 "another --out folder") from None
        try:
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # the run before removed this file while we opened it: lock the one that is there now
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            path.unlink()
        os.close(fd)
        if made:
            with contextlib.suppress(OSError):
                out.rmdir()  # only where empty
