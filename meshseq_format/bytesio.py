"""Little-endian fields and LEB128 varints, with bounds-checked reading (spec "Conventions");
regular-file reads; atomic writes of a file or of several files into a directory (staging,
a journal, recovery after a kill)."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import socket
import stat
import struct
import uuid
from collections.abc import Callable, Collection, Iterable
from typing import BinaryIO

from .errors import CorruptStreamError, InputFormatError, LimitExceededError

MAX_VARINT_BYTES = 10


class ByteWriter:
    def __init__(self) -> None:
        self._buf = bytearray()

    def u8(self, value: int) -> None:
        self._buf += struct.pack("<B", value)

    def f64(self, value: float) -> None:
        self._buf += struct.pack("<d", value)

    def varuint(self, value: int) -> None:
        if value < 0:
            raise ValueError("varuint of a negative number")
        while True:
            byte = value & 0x7F
            value >>= 7
            if value:
                self._buf.append(byte | 0x80)
            else:
                self._buf.append(byte)
                return

    def svarint(self, value: int) -> None:
        """Zig-zag mapped signed varint: 0, -1, 1, -2, ... -> 0, 1, 2, 3, ..."""
        self.varuint((value << 1) if value >= 0 else ((-value << 1) - 1))

    def raw(self, data: bytes) -> None:
        self._buf += data

    def getvalue(self) -> bytes:
        return bytes(self._buf)


class ByteReader:
    """Reads fields from ``data``; running past its end raises CorruptStreamError naming ``what``."""

    def __init__(self, data: bytes | memoryview, what: str) -> None:
        self._data = memoryview(data)
        self._pos = 0
        self.what = what

    @property
    def remaining(self) -> int:
        return len(self._data) - self._pos

    @property
    def position(self) -> int:
        return self._pos

    def take(self, n: int) -> memoryview:
        if n < 0 or n > self.remaining:
            raise CorruptStreamError(f"{self.what}: truncated (needs {n} more bytes, {self.remaining} left)")
        view = self._data[self._pos:self._pos + n]
        self._pos += n
        return view

    def _unpack(self, fmt: str, size: int):
        return struct.unpack(fmt, self.take(size))[0]

    def u8(self) -> int:
        return self._unpack("<B", 1)

    def f64(self) -> float:
        return self._unpack("<d", 8)

    def varuint(self, limit: int = (1 << 63) - 1, name: str = "value") -> int:
        """A varint no larger than ``limit`` (else CorruptStreamError naming ``name``)."""
        value = 0
        for i in range(MAX_VARINT_BYTES):
            byte = self.u8()
            value |= (byte & 0x7F) << (7 * i)
            if not byte & 0x80:
                if value > limit:
                    raise CorruptStreamError(f"{self.what}: {name} {value} exceeds its limit {limit}")
                return value
        raise CorruptStreamError(f"{self.what}: varint longer than {MAX_VARINT_BYTES} bytes")

    def svarint(self, limit: int = (1 << 62), name: str = "value") -> int:
        z = self.varuint(2 * limit, name)
        return (z >> 1) if not z & 1 else -((z + 1) >> 1)

    def rest(self) -> memoryview:
        return self.take(self.remaining)

    def expect_end(self) -> None:
        if self.remaining:
            raise CorruptStreamError(f"{self.what}: {self.remaining} unexpected trailing bytes")


# ---------------------------------------------------------------- atomic writes

#: Every staging name (a file or a directory): ``.NAME`` + this + ``HOST-PID-HEX`` (+ ``.tmp``
#: for a file): the writer's machine and process, so that only a writer gone from this
#: machine counts as stale (a folder may be shared with other machines or containers).
STAGING_MARK = ".meshseq-staging-"
#: This machine's name as staging names carry it.
STAGING_HOST = re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname()) or "_"
_STAGING_HEX = 12
_STAGING = re.compile(r"\..*" + re.escape(STAGING_MARK) + rf"([A-Za-z0-9._]+)-(\d+)-[0-9a-f]{{{_STAGING_HEX}}}(\.tmp)?")
#: In a staging directory, the list of its moves: it exists once every file is staged (the commit).
JOURNAL = "journal.json"


def _staging_name(target: str | os.PathLike, suffix: str = "") -> str:
    base = os.path.basename(os.path.abspath(target))
    return f".{base}{STAGING_MARK}{STAGING_HOST}-{os.getpid()}-{uuid.uuid4().hex[:_STAGING_HEX]}{suffix}"


def check_replaceable(path: str | os.PathLike) -> None:
    """Refuse (``FileExistsError`` naming ``path``) to replace anything at ``path`` that is
    not a regular file: a device, a FIFO, a socket, a directory or a symbolic link (which
    may point at one, e.g. ``/proc/self/fd/1``)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        kind = ("a symbolic link" if stat.S_ISLNK(mode) else "a directory" if stat.S_ISDIR(mode)
                else "a device, FIFO or socket")
        raise FileExistsError(errno.EEXIST, f"exists and is {kind}, not a regular file; refusing to replace it",
                              os.fspath(path))


def probe_writable(directory: str | os.PathLike, target: str | os.PathLike) -> None:
    """Check, by creating and removing an empty file, that ``directory`` takes new files;
    the error (an ``OSError``) names ``target``, the path the caller asked for."""
    probe = os.path.join(directory, _staging_name(target, ".tmp"))
    try:
        os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
    except OSError as err:
        raise OSError(err.errno, f"cannot write here ({err.strerror})", os.fspath(target)) from None
    os.unlink(probe)


def write_atomically(path: str | os.PathLike, data: bytes | Callable[[BinaryIO], None]) -> None:
    """Write ``data`` (bytes, or a function that writes to the open binary file) to
    ``path`` through a staging file in the same directory that replaces the target
    only when complete and flushed to disk (a failure, Ctrl-C or a crash leaves no
    partial file; a ``kill -9`` at most a hidden ``.NAME.meshseq-staging-HOST-PID-HEX.tmp``,
    which the next write into the directory removes: ``recover_staging``).  Only a
    regular file is replaced (``check_replaceable``); errors name ``path``.  The file
    gets the usual permissions (umask), unlike a ``mkstemp`` file's 0600.  The
    project's one routine for writing a file (``write_files_atomically`` for several)."""
    check_replaceable(path)
    directory = os.path.dirname(os.path.abspath(path))
    recover_staging(directory)
    staging = os.path.join(directory, _staging_name(path, ".tmp"))
    try:
        try:
            f = open(staging, "xb")
        except OSError as err:
            raise OSError(err.errno, f"cannot write here ({err.strerror})", os.fspath(path)) from None
        with f:
            if callable(data):
                data(f)
            else:
                f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(staging, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(staging)
        raise


def write_files_atomically(directory: str | os.PathLike, files: Iterable[tuple[str, bytes]],
                           remove: Collection[str] = ()) -> None:
    """Write ``files`` (``(name, bytes)`` pairs, consumed one at a time) into ``directory``
    and delete the files named in ``remove``, so that the directory shows all of it or
    none of it.  The files are written into a staging directory first.  A new or empty
    ``directory`` is that staging directory renamed into place: it appears complete or
    not at all, even under ``kill -9``.  Into a directory that holds other files, the
    staged files are moved once all are written, by a journal: the staging directory's
    ``journal.json``, written atomically, commits the moves.  A kill before the commit
    leaves staging that the next write removes; a kill after it, a journal that the
    next write into the directory carries out (``recover_staging``), and until then
    ``unfinished_writes`` names it, so that readers refuse the half-moved directory."""
    directory = os.path.abspath(directory)
    whole = not os.path.isdir(directory) or not os.listdir(directory)
    home = os.path.dirname(directory) if whole else directory
    os.makedirs(home, exist_ok=True)
    recover_staging(home)
    staging = os.path.join(home, _staging_name(directory))
    committed = False
    try:
        os.mkdir(staging)   # inside: a signal right after it must still clean up
        names = []
        for name, data in files:
            if os.path.basename(name) != name or name in ("", ".", "..", JOURNAL):
                raise ValueError(f"not a plain file name: {name!r}")
            with open(os.path.join(staging, name), "wb") as f:
                f.write(data)
            names.append(name)
        if whole:
            os.replace(staging, directory)    # one rename: onto nothing, or onto an empty directory
            return
        write_atomically(os.path.join(staging, JOURNAL),
                         json.dumps({"move": names, "remove": sorted(set(remove) - set(names))}).encode())
        committed = True
        _carry_out(staging)
    except BaseException:
        if committed:    # the moves are decided: finish them, or leave the journal to the next write
            with contextlib.suppress(OSError, ValueError):
                _carry_out(staging)
        else:
            shutil.rmtree(staging, ignore_errors=True)
        raise


def _journal(staging: str) -> dict | None:
    """The moves that the staging directory's journal commits (None: no journal, or one
    that is not ``write_files_atomically``'s)."""
    try:
        with open(os.path.join(staging, JOURNAL), "rb") as f:
            plan = json.load(f)
    except (OSError, ValueError):
        return None
    lists = [plan.get("move"), plan.get("remove")] if isinstance(plan, dict) else [None]
    if not all(isinstance(names, list) and all(isinstance(n, str) and n == os.path.basename(n)
                                               and n not in ("", ".", "..") for n in names) for names in lists):
        return None
    return plan


def _carry_out(staging: str) -> None:
    """Carry out the committed journal of ``staging`` in the directory around it (again,
    after a kill: every step can be repeated) and remove the staging directory."""
    plan = _journal(staging)
    if plan is None:
        raise ValueError(f"{staging}: no journal")
    directory = os.path.dirname(staging)
    for name in plan["remove"]:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(os.path.join(directory, name))
    for name in plan["move"]:
        if os.path.lexists(os.path.join(staging, name)):
            os.replace(os.path.join(staging, name), os.path.join(directory, name))
    os.unlink(os.path.join(staging, JOURNAL))
    os.rmdir(staging)


def _stale_staging(directory: str | os.PathLike) -> list[os.DirEntry]:
    """The staging in ``directory`` of writers of this machine that no longer run."""
    try:
        entries = list(os.scandir(directory))
    except (FileNotFoundError, NotADirectoryError):
        return []
    return [entry for entry in entries
            if (match := _STAGING.fullmatch(entry.name)) and match.group(1) == STAGING_HOST
            and not _running(int(match.group(2)))]


def recover_staging(directory: str | os.PathLike) -> None:
    """Clean up after the writers that a ``kill -9`` or a crash stopped in ``directory``:
    their staging files are removed, their staging directories too unless a journal
    committed their moves, which are then carried out (rolled forward).  Staging of a
    writer still running, or of another machine, is left alone.  Every write calls it for its directory."""
    for entry in _stale_staging(directory):
        if not entry.is_dir(follow_symlinks=False):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
        elif _journal(entry.path) is not None:
            with contextlib.suppress(OSError):   # another writer finishing it now; else the journal stays
                _carry_out(entry.path)
        else:
            shutil.rmtree(entry.path, ignore_errors=True)


def unfinished_writes(directory: str | os.PathLike) -> list[str]:
    """The staging directories in ``directory`` whose committed moves into it are not
    done yet (a writer doing them now, or one killed meanwhile): until they are, the
    directory holds some of the new files and some of the old."""
    try:
        entries = list(os.scandir(directory))
    except (FileNotFoundError, NotADirectoryError):
        return []
    return sorted(entry.path for entry in entries if _STAGING.fullmatch(entry.name)
                  and entry.is_dir(follow_symlinks=False) and _journal(entry.path) is not None)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def open_regular_file(path: str | os.PathLike, what: str | None = None) -> BinaryIO:
    """``path`` opened for binary reading; a FIFO, a device or a directory is refused
    (``InputFormatError``, starting with ``what``, default the path) without blocking on it."""
    label = os.fspath(path) if what is None else what
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise InputFormatError(f"{label}: cannot read ({err.strerror or err})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file (a FIFO, device or socket)"
        raise InputFormatError(f"{label}: {kind}; refused")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def read_file(path: str | os.PathLike, max_bytes: int, what: str | None = None, *, prefix: bool = False) -> bytes:
    """The bytes of the regular file ``path`` (``open_regular_file``), never more than
    ``max_bytes``: a longer file raises ``LimitExceededError`` unless ``prefix``, which
    reads just its first ``max_bytes`` bytes."""
    label = os.fspath(path) if what is None else what
    with open_regular_file(path, what) as f:
        size = os.fstat(f.fileno()).st_size
        if size > max_bytes and not prefix:
            raise LimitExceededError(f"{label}: {size:,} bytes, more than the limit of {max_bytes:,} "
                                     f"(raise Limits.max_input_bytes for trusted data)")
        try:
            # reads what fstat announced (read(n) allocates n up front), plus one byte to
            # tell a file that grew meanwhile
            data = f.read(min(size, max_bytes) + (0 if prefix and size >= max_bytes else 1))
        except OSError as err:
            raise InputFormatError(f"{label}: cannot read ({err.strerror or err})") from None
    if len(data) > max_bytes:
        raise LimitExceededError(f"{label}: more than the limit of {max_bytes:,} bytes (it grew while read)")
    return data
