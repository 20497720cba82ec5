"""Output files and directories: teleobs deletes only what it wrote, and a result appears
complete or not at all.

`prepare_output` does everything that can fail about a location before any work starts: it
checks the path, creates the missing parents and a temporary directory beside the output
(`.NAME.teleobs-tmp-PID-START-MACHINE-XXXX`, holding the marker `.teleobs-run`), and removes
the temporary directories that earlier teleobs processes, provably ended (`owner_state`), left
there. At the end the marker gets the manifest of what was written and the temporary directory
is renamed into place in one move that fails, rather than replaces, when something appeared at
the output meanwhile (the result is then kept beside it, under a name the error reports).
``--force`` replaces only a directory that holds nothing but what its marker's manifest lists,
and deletes the old one only once the new one is in place. A failure or an interruption
removes the temporary directory and the parents teleobs created.
"""

from __future__ import annotations

import csv
import ctypes
import errno
import functools
import hashlib
import io
import json
import math
import os
import re
import shutil
import socket
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import Any, NoReturn

from . import _signals

#: the file that marks a directory as written by teleobs (JSON: kind, command, version, time)
MARKER = ".teleobs-run"
#: what --force may replace (an interrupted sweep's DIR.partial is "sweep-partial", a Dask
#: LocalCluster's scratch directory "scratch")
OUTPUT_KINDS = ("run", "sweep", "reproduce", "plot", "animation", "compare")
#: outputs drawn from a run: their --force replaces only an output of the same kind
DRAWN_KINDS = ("plot", "animation")
KINDS = (*OUTPUT_KINDS, "sweep-partial", "scratch")
#: places no output goes, whatever --force says (checked on the resolved path)
SYSTEM_DIRS = ("/bin", "/boot", "/dev", "/etc", "/lib", "/lib32", "/lib64", "/libx32", "/proc",
               "/run", "/sbin", "/sys", "/usr", "/var/lock", "/var/run")
#: a temporary's name: its owner's PID, start time and machine tag (`_machine_tag`)
_TMP_NAME = re.compile(r"^\..*\.teleobs-tmp-(\d+)-(\d+)-([0-9a-f]{8})-[A-Za-z0-9_]+$")
_MARKER_MAX_BYTES = 16 << 20  # the manifest of a large output
#: the lock file of a directory a process works in (an interrupted sweep's DIR.partial)
LOCK = ".teleobs-lock"
_BOOT_ID = "/proc/sys/kernel/random/boot_id"
#: the longest file name and path the kernel takes (Linux's NAME_MAX and PATH_MAX)
NAME_MAX, PATH_MAX = 255, 4096


class OutputError(ValueError):
    """An output location that cannot be used as asked; the message is one line."""


class Interrupted(KeyboardInterrupt):
    """An interruption (Ctrl-C, SIGTERM) with a message saying what was kept."""


def where(flag: str, raw: str | os.PathLike[str]) -> str:
    """``--out = 'runs/x'``: how a message names the location the user gave."""
    return f"{flag} = {os.fspath(raw)!r}"


def why(exc: OSError) -> str:
    """The reason of an OSError without its file name (the message names the place)."""
    return exc.strerror or str(exc) or type(exc).__name__


# -- checking a path ------------------------------------------------------------------------


def check_path(raw: str | os.PathLike[str], flag: str = "--out", want_dir: bool = True) -> Path:
    """The resolved location of ``raw``, or `OutputError` (one line) when teleobs must not
    write there. The final component is never a symbolic link, so the result is a real path."""
    text = os.fspath(raw)
    here = where(flag, text)
    if text == "":
        raise OutputError(f"{here}: is empty; name the output")
    bad = next((c for c in text if ord(c) < 32 or 127 <= ord(c) < 160
                or c in "\u2028\u2029"), None)
    if bad is not None:
        # a newline or escape in a file name breaks every listing and script that reads it
        raise OutputError(f"{here}: contains the control character U+{ord(bad):04X}; "
                          "name the output without it")
    if text.strip("/") == "":
        raise OutputError(f"{here}: is the root directory")
    _refuse_too_long(text, here)
    stripped = text.rstrip("/")
    last = stripped.rsplit("/", 1)[-1]
    if last in (".", ".."):
        raise OutputError(f"{here}: ends in {last!r}; name the output itself, "
                          "not a directory it would be in")
    if os.path.islink(stripped):
        raise OutputError(f"{here}: is a symbolic link; teleobs writes only to a real path")
    real = Path(os.path.realpath(stripped))
    lexical = Path(os.path.realpath(os.path.normpath(os.path.abspath(stripped))))
    if real != lexical:
        # `link/..` means the link target's parent to the system, the link's to a reader
        raise OutputError(f"{here}: '..' after a symbolic link leads to {str(real)!r}, not to "
                          f"{str(lexical)!r} as it reads; give the path without '..'")
    _refuse_special(real, here)
    _refuse_non_directories(real, here, want_dir)
    return real


def _refuse_too_long(text: str, here: str) -> None:
    """A component longer than NAME_MAX bytes, or a path longer than PATH_MAX, which the
    kernel refuses (``File name too long``); also the temporary beside it must fit."""
    for part in text.split("/"):
        size = len(os.fsencode(part))
        if size > NAME_MAX:
            raise OutputError(f"{here}: the name {_cut(part, 40)!r}... is {size} bytes long; "
                              f"a file name may have at most {NAME_MAX}")
    size = len(os.fsencode(os.path.abspath(text)))
    if size >= PATH_MAX - NAME_MAX:  # room for the temporary's name beside it
        raise OutputError(f"{here}: the path is {size} bytes long; teleobs writes paths of at "
                          f"most {PATH_MAX - NAME_MAX - 1} bytes (the system's limit is "
                          f"{PATH_MAX})")


def _cut(name: str, size: int) -> str:
    """The longest start of ``name`` that is at most ``size`` bytes (whole characters)."""
    return os.fsencode(name)[:size].decode("utf-8", "ignore")


def _refuse_special(real: Path, here: str) -> None:
    cwd = Path(os.path.realpath(os.getcwd()))
    if real == cwd:
        raise OutputError(f"{here}: is the working directory")
    if real in cwd.parents:
        raise OutputError(f"{here}: contains the working directory")
    for system in SYSTEM_DIRS:
        if real == Path(system) or Path(system) in real.parents:
            raise OutputError(f"{here}: is under the system directory {system}")


def _refuse_non_directories(real: Path, here: str, want_dir: bool) -> None:
    parent = _first_existing(real.parent)
    if not parent.is_dir():
        raise OutputError(f"{here}: {str(parent)!r} is not a directory")
    try:
        st = os.lstat(real)
    except FileNotFoundError:
        st = None
    if st is not None and want_dir and not stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{here}: exists and is not a directory")
    if st is not None and not want_dir and not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{here}: exists and is not a regular file")


def _first_existing(path: Path) -> Path:
    while not os.path.lexists(path) and path != path.parent:
        path = path.parent
    return path


def _make_parents(parent: Path, here: str) -> list[Path]:
    """Create the missing directories down to ``parent``; the ones this call created."""
    missing = []
    while not os.path.lexists(parent):
        missing.append(parent)
        parent = parent.parent
    created = []
    for d in reversed(missing):
        try:
            os.mkdir(d)
            created.append(d)
        except FileExistsError:
            continue  # made meanwhile by someone else: not ours to remove
        except OSError as exc:
            _remove_empty(created)
            raise OutputError(f"{here}: cannot create {str(d)!r}: {why(exc)}") from None
    return created


def _remove_empty(created: list[Path]) -> None:
    for d in reversed(created):
        try:
            os.rmdir(d)
        except OSError:
            return  # not empty any more (or gone): leave it and everything above it


# -- markers and stale temporaries ----------------------------------------------------------


def write_marker(d: Path, kind: str, command: str, manifest: bool = False) -> None:
    """Mark ``d`` as written by teleobs; with ``manifest``, list everything ``d`` now holds
    (``--force`` replaces only a directory that holds nothing else)."""
    from . import __version__

    record: dict[str, Any] = {"teleobs": __version__, "kind": kind, "command": command,
                              **owner(), "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    if manifest:
        record["files"] = _listing(d)
    write_atomically(d / MARKER, json.dumps(record, indent=2) + "\n")


def read_marker(d: Path) -> dict[str, Any] | None:
    """The marker of a directory teleobs wrote, or None (no marker, or not one of teleobs's)."""
    path = d / MARKER
    try:
        st = os.lstat(path)
        if not stat.S_ISREG(st.st_mode) or st.st_size > _MARKER_MAX_BYTES:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("kind") not in KINDS:
        return None
    return data


# -- what teleobs wrote in a directory --------------------------------------------------------


def _entries(d: Path, rel: str = "") -> Iterator[tuple[str, str, Path]]:
    """Every entry under ``d``, sorted, as (relative path, manifest form, path): a directory's
    form ends in '/', a regular file's is its path, anything else's ends in '?' (never listed).
    A directory is descended into after it is given."""
    for entry in sorted(os.scandir(d), key=lambda e: e.name):
        path = f"{rel}{entry.name}"
        if entry.is_dir(follow_symlinks=False):
            yield path, path + "/", Path(entry.path)
            yield from _entries(Path(entry.path), path + "/")
        else:
            yield path, path if entry.is_file(follow_symlinks=False) else path + "?", \
                Path(entry.path)


def _listing(d: Path) -> list[str]:
    return [form for path, form, _ in _entries(d)
            if path not in (MARKER, f".{MARKER}.tmp")]


def foreign_entry(d: Path, marker: Mapping[str, Any]) -> str | None:
    """The first entry of ``d`` that teleobs did not write there (that its marker's manifest
    does not list), or None. A plot or animation teleobs drew into it later (its own marked,
    clean directory, e.g. ``RUN/plots``) and a killed teleobs's temporary are teleobs's too;
    another run inside is not."""
    files = marker.get("files")
    listed = {f for f in files if isinstance(f, str)} if isinstance(files, list) else set()
    return _first_foreign(d, "", listed)


def _first_foreign(d: Path, rel: str, listed: set[str]) -> str | None:
    for entry in sorted(os.scandir(d), key=lambda e: e.name):
        path, full = f"{rel}{entry.name}", Path(entry.path)
        if entry.is_dir(follow_symlinks=False):
            if f"{path}/" in listed:  # a plot drawn again since is teleobs's as well
                found = _first_foreign(full, f"{path}/", listed)
                if found is not None and not _drawn_by_teleobs(full):
                    return found
            elif not (_ended_temporary(entry.name) or _drawn_by_teleobs(full)):
                return path
        elif not (path == MARKER or _ended_temporary(entry.name)
                  or (path in listed and entry.is_file(follow_symlinks=False))):
            return path
    return None


def _drawn_by_teleobs(d: Path) -> bool:
    marker = read_marker(d)
    return (marker is not None and marker["kind"] in DRAWN_KINDS
            and isinstance(marker.get("files"), list) and foreign_entry(d, marker) is None)


def _foreign_or_unreadable(d: Path, marker: Mapping[str, Any]) -> bool:
    try:
        return foreign_entry(d, marker) is not None
    except OSError:
        return True


# -- who owns a temporary or a lock -------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _machine() -> dict[str, str] | None:
    """What tells this machine and PID namespace apart (boot id, PID namespace, host name),
    or None where the system does not say (then no owner is ever proven to have ended)."""
    try:
        with open(_BOOT_ID, encoding="ascii") as fh:
            boot = fh.read().strip()
        ns = os.readlink("/proc/self/ns/pid")
    except (OSError, UnicodeDecodeError):
        return None
    return {"boot_id": boot, "pid_ns": ns, "host": socket.gethostname()} if boot else None


def _machine_tag() -> str:
    """The machine as 8 hex digits for a temporary's name; 00000000 where unknown."""
    here = _machine()
    if here is None:
        return "0" * 8
    return hashlib.sha256(json.dumps(here, sort_keys=True).encode()).hexdigest()[:8]


def _process(pid: int) -> tuple[bytes, int] | None:
    """The state and start time (field 22 of /proc/PID/stat: clock ticks after boot) of
    process ``pid``; None if there is no such process."""
    try:
        with open(f"/proc/{int(pid)}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
        return fields[0], int(fields[19])  # fields 3 and 22: after the name in parentheses
    except (OSError, IndexError, ValueError, OverflowError):
        return None


def owner(pid: int | None = None) -> dict[str, Any]:
    """What a lock or marker records of its owner: this process (or process ``pid`` of this
    machine): its PID, start time, and the machine (`_machine`)."""
    pid = os.getpid() if pid is None else pid
    proc = _process(pid)
    return {"pid": pid, "pid_start": proc[1] if proc else None,
            **(_machine() or {"host": socket.gethostname()})}


def owner_state(rec: Mapping[str, Any]) -> str:
    """``"self"``, ``"ended"`` (provably: recorded on this machine, in this PID namespace,
    and no process has its PID with its start time), ``"running"``, or ``"unknown"`` (from
    another machine, boot or container, or not said: it may be running). Only an ended
    owner's temporaries and locks are taken over."""
    pid, start = rec.get("pid"), rec.get("pid_start")
    here = _machine()
    if (type(pid) is not int or pid <= 0 or here is None
            or any(rec.get(k) != v for k, v in here.items())):
        return "unknown"
    proc = _process(pid)
    if proc is None or proc[0] == b"Z":  # no such process, or one that has ended (a zombie)
        return "ended"
    if type(start) is not int:
        return "unknown"
    if proc[1] != start:
        return "ended"  # the PID was reused by a later process
    return "self" if pid == os.getpid() else "running"


def _who(rec: Mapping[str, Any]) -> str:
    host = rec.get("host")
    return f"teleobs process {rec.get('pid', '?')}" + (f" on {host}" if host else "")


def take_lock(d: Path, here: str, what: str) -> None:
    """Make this process the owner of ``d`` (its `LOCK` file); `OutputError` as `check_lock`."""
    check_lock(d, here, what)
    write_atomically(d / LOCK, json.dumps(owner()) + "\n")


def check_lock(d: Path, here: str, what: str) -> None:
    """`OutputError`, saying how to clear it by hand, when another process holds ``d``'s
    `LOCK` and has not provably ended (`owner_state`)."""
    path = d / LOCK
    try:
        data = json.loads(read_bounded(path, 4096))
    except FileNotFoundError:
        data = None
    except (OSError, ValueError):
        data = {}
    if data is not None:
        rec = data if isinstance(data, dict) else {}
        if owner_state(rec) not in ("self", "ended"):
            raise OutputError(f"{here}: {str(d)!r} belongs to {what} that is still running "
                              f"or not provably ended ({_who(rec)}); if it has ended, delete "
                              f"{str(path)!r} and run the command again")


def release_lock(d: Path) -> None:
    """Remove ``d``'s `LOCK` if this process holds it."""
    try:
        if owner_state(json.loads(read_bounded(d / LOCK, 4096))) == "self":
            os.unlink(d / LOCK)
    except (OSError, ValueError, AttributeError):
        pass


def clean_stale(parent: Path) -> list[Path]:
    """Remove, and report on stderr, the temporaries in ``parent`` that a teleobs process left
    when it was killed (provably ended: `owner_state`); the removed paths."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    for entry in entries:
        m = _TMP_NAME.match(entry.name)
        if m is None or not _ended_temporary(entry.name):
            continue
        path = Path(entry.path)
        try:
            if not _is_teleobs_temporary(path):
                continue
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(path)
            else:
                os.unlink(path)
        except OSError:
            continue  # cannot remove it: not worth failing the command over
        removed.append(path)
        print(f"teleobs: removed {str(path)!r}, left by teleobs process {m.group(1)}, which "
              "ended without finishing", file=sys.stderr)
    return removed


def _ended_temporary(name: str) -> bool:
    """Whether ``name`` is a teleobs temporary whose owner has provably ended."""
    m = _TMP_NAME.match(name)
    return m is not None and m.group(3) == _machine_tag() and owner_state(
        {"pid": int(m.group(1)), "pid_start": int(m.group(2)), **(_machine() or {})}) == "ended"


def _is_teleobs_temporary(path: Path) -> bool:
    """A directory with teleobs's marker (or still empty), or a regular file."""
    st = os.lstat(path)
    if stat.S_ISREG(st.st_mode):
        return True
    if not stat.S_ISDIR(st.st_mode):
        return False
    return read_marker(path) is not None or not any(os.scandir(path))


def _temporary_prefix(real: Path) -> str:
    # the owner in the name (a file has no marker); cut to stay within NAME_MAX
    proc = _process(os.getpid())
    return (f".{_cut(real.name, 100)}.teleobs-tmp-{os.getpid()}-{proc[1] if proc else 0}-"
            f"{_machine_tag()}-")


# -- renames that never replace -------------------------------------------------------------

_AT_FDCWD = -100
_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2


def _renameat2() -> Any:
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


_RENAMEAT2 = _renameat2() if sys.platform.startswith("linux") else None


def _kernel_rename(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False where the system or file system lacks it."""
    if _RENAMEAT2 is None:
        return False
    if _RENAMEAT2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    if code in (errno.EEXIST, errno.ENOTEMPTY):
        raise FileExistsError(code, os.strerror(code), os.fspath(dst))
    raise OSError(code, os.strerror(code), os.fspath(src))


def rename_noreplace(src: Path, dst: Path) -> None:
    """Move ``src`` to ``dst`` in one step; `FileExistsError` if ``dst`` exists (even empty)."""
    if _kernel_rename(src, dst, _RENAME_NOREPLACE):
        return
    # portable: reserve dst with mkdir (atomic), then rename onto the empty reservation,
    # which rename refuses (ENOTEMPTY) if someone has put something in it meanwhile
    os.mkdir(dst)
    try:
        os.rename(src, dst)
    except OSError as exc:
        if exc.errno in (errno.EEXIST, errno.ENOTEMPTY):
            raise FileExistsError(exc.errno, os.strerror(exc.errno), os.fspath(dst)) from None
        os.rmdir(dst)
        raise


def exchange(a: Path, b: Path) -> None:
    """Swap two existing paths (atomically where renameat2 exists)."""
    if _kernel_rename(a, b, _RENAME_EXCHANGE):
        return
    aside = a.with_name(a.name + ".swap")
    os.rename(b, aside)
    try:
        os.rename(a, b)
    except OSError:
        os.rename(aside, b)
        raise
    os.rename(aside, a)


# -- an output directory --------------------------------------------------------------------


class Output:
    """An output directory being written: checked, its parents and its temporary directory
    made; `commit` moves the result into place, `discard` removes what was made.

    As a context manager: commits on success, discards on any exception (or interruption).
    """

    def __init__(self, raw: str | os.PathLike[str], force: bool, kind: str, command: str,
                 flag: str = "--out"):
        self.raw, self.flag, self.kind, self.command = os.fspath(raw), flag, kind, command
        self.where = where(flag, self.raw)
        self.real = check_path(self.raw, flag)
        self.replaces = self._replaceable(force)
        self.created = _make_parents(self.real.parent, self.where)
        self.result: Path | None = None
        self._finished = False
        self.tmp = Path()  # none yet: discard() removes nothing
        try:
            # made and marked with the signals held: one that arrives meanwhile is raised
            # when they are released, inside this try, so the directory never leaks
            with _signals.blocked():
                clean_stale(self.real.parent)
                self.tmp = Path(tempfile.mkdtemp(prefix=_temporary_prefix(self.real),
                                                 dir=self.real.parent))
                os.chmod(self.tmp, 0o777 & ~_umask())  # mkdtemp's 0700 is not a normal mode
                write_marker(self.tmp, kind, command)
        except BaseException as exc:
            self.discard()
            if isinstance(exc, OSError):
                raise OutputError(f"{self.where}: cannot write in {str(self.real.parent)!r}: "
                                  f"{why(exc)}") from None
            raise

    @property
    def path(self) -> Path:
        """The output as the user named it."""
        return Path(self.raw)

    def _replaceable(self, force: bool) -> tuple[int, int] | None:
        """The identity of an existing output that --force may replace (else None)."""
        try:
            st = os.lstat(self.real)
        except FileNotFoundError:
            return None
        if not force:
            raise OutputError(f"{self.where}: already exists (use --force to replace it)")
        marker = read_marker(self.real)
        if marker is None:
            raise OutputError(f"{self.where}: not written by teleobs (no {MARKER}), so "
                              "--force does not replace it; remove it yourself")
        if marker["kind"] not in OUTPUT_KINDS:
            raise OutputError(f"{self.where}: holds an interrupted sweep's runs, not an "
                              "output; --force does not replace it")
        if self.kind in DRAWN_KINDS and marker["kind"] != self.kind:
            raise OutputError(f"{self.where}: holds a teleobs {marker['kind']} output; "
                              f"--force of `teleobs {self.kind}` replaces only its own kind")
        self._refuse_foreign(marker, "")
        return st.st_dev, st.st_ino

    def _refuse_foreign(self, marker: dict[str, Any], when: str) -> None:
        """`OutputError` naming the first entry of the output that teleobs did not write."""
        if not isinstance(marker.get("files"), list):
            raise OutputError(f"{self.where}: its {MARKER} lists no files (written by an "
                              "older teleobs), so --force cannot tell teleobs's files from "
                              "yours; remove it yourself")
        try:
            foreign = foreign_entry(self.real, marker)
        except OSError as exc:
            raise OutputError(f"{self.where}: cannot be read: {why(exc)}") from None
        if foreign is not None:
            raise OutputError(f"{self.where}: holds {foreign!r}, which teleobs did not "
                              f"write{when}; --force replaces only what teleobs wrote")

    @contextmanager
    def writing(self) -> Iterator[Path]:
        """Write into the temporary directory: an OSError (full disk, file-size limit, ...)
        becomes one line naming the output."""
        try:
            yield self.tmp
        except OSError as exc:
            raise OutputError(f"{self.where}: cannot write{self._what(exc)}: {why(exc)}") \
                from None

    def _what(self, exc: OSError) -> str:
        if not exc.filename:
            return ""
        name = Path(os.fspath(exc.filename))
        try:
            return f" {name.relative_to(self.tmp)}"
        except ValueError:
            return f" {str(name)!r}"

    def commit(self) -> Path:
        """Move the result into place; `OutputError` (the result kept under a reported name)
        when the output appeared or changed while teleobs was running."""
        if self._finished:
            return self.result or self.real
        _signals.check()  # an interruption that was swallowed on the way: nothing moves
        self._finished = True
        try:  # the manifest: what a later --force may delete
            write_marker(self.tmp, self.kind, self.command, manifest=True)
        except OSError as exc:
            raise OutputError(f"{self.where}: cannot write {MARKER}: {why(exc)}") from None
        try:
            if check_path(self.raw, self.flag) != self.real:
                raise OutputError(f"{self.where}: now leads somewhere else than when "
                                  "teleobs started")
        except OutputError as exc:
            self._keep(f"{exc} (it changed while teleobs was running)")
        if self.replaces is not None and os.path.lexists(self.real):
            self._replace()
        else:
            self._move(self.tmp)
        self.result = self.real
        return self.real

    def _move(self, src: Path) -> None:
        try:
            rename_noreplace(src, self.real)
        except FileExistsError:
            self._keep(f"{self.where}: appeared while teleobs was running (another run, or "
                       "you); it is left as it is")
        except OSError as exc:
            self._keep(f"{self.where}: cannot move the result into place: {why(exc)}")

    def _replace(self) -> None:
        """--force: swap the new result with the old marked directory, then delete the old."""
        marker = read_marker(self.real)
        if self._identity(self.real) != self.replaces or marker is None:
            self._keep(f"{self.where}: was replaced while teleobs was running; it is left as "
                       "it is")
        self._still_ours(marker)
        try:
            exchange(self.tmp, self.real)
        except OSError as exc:
            self._keep(f"{self.where}: cannot move the result into place: {why(exc)}")
        # the old output is now at the temporary's name: still the one checked, all teleobs's?
        if self._identity(self.tmp) != self.replaces or _foreign_or_unreadable(self.tmp, marker):
            exchange(self.tmp, self.real)  # lost a race: put theirs back
            self._keep(f"{self.where}: changed while teleobs was running; it is left as it is")
        shutil.rmtree(self.tmp, ignore_errors=True)

    def _still_ours(self, marker: dict[str, Any]) -> None:
        """Keep the result aside if something teleobs did not write appeared in the output
        while teleobs ran (it is never deleted)."""
        try:
            self._refuse_foreign(marker, " (it appeared while teleobs was running)")
        except OutputError as exc:
            self._keep(f"{exc}; the output is left as it is")

    @staticmethod
    def _identity(path: Path) -> tuple[int, int] | None:
        try:
            st = os.lstat(path)
        except OSError:
            return None
        return st.st_dev, st.st_ino

    def _keep(self, message: str) -> NoReturn:
        """Give the finished result a visible name beside the output and raise ``message``."""
        for i in range(1, 1000):
            kept = self.tmp.with_name(f"{_cut(self.real.name, 200)}.kept-{os.getpid()}"
                                      + (f"-{i}" if i > 1 else ""))
            try:
                rename_noreplace(self.tmp, kept)
            except FileExistsError:
                continue
            except OSError as exc:
                raise OutputError(f"{message}; the result could not be kept either: "
                                  f"{why(exc)}") from None
            self.result = kept
            raise OutputError(f"{message}; this result is kept in {str(kept)!r}")
        raise OutputError(f"{message}; the result could not be kept either")

    def discard(self) -> None:
        """Remove the temporary directory and the (still empty) parents teleobs created."""
        self._finished = True
        if self.tmp != Path():
            shutil.rmtree(self.tmp, ignore_errors=True)
        _remove_empty(self.created)

    def __enter__(self) -> Output:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc is not None:
            self.discard()
            return
        try:
            self.commit()
        finally:
            self.discard()


def prepare_output(out: str | os.PathLike[str], force: bool = False, kind: str = "run",
                   command: str = "", flag: str = "--out") -> Output:
    """Check ``out`` and make its temporary directory now, before any work (see `Output`)."""
    return Output(out, force, kind, command, flag)


@contextmanager
def atomic_dir(out: str | os.PathLike[str], force: bool = False, kind: str = "run",
               command: str = "") -> Iterator[Path]:
    """Yield a temporary directory that becomes ``out`` in one move on success; on any
    failure (or interruption) it is removed and ``out`` is left as it was."""
    with prepare_output(out, force, kind, command) as output, output.writing() as tmp:
        yield tmp


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


# -- one output file ------------------------------------------------------------------------


class OutputFile:
    """A file to be written at the end (e.g. ``bench --json``): checked, its parents made and
    a temporary file beside it created now; `commit` writes and renames it into place.
    An existing file is replaced only if ``ours(path)`` says teleobs wrote it."""

    def __init__(self, raw: str | os.PathLike[str], flag: str, ours: Callable[[Path], bool],
                 what: str):
        self.raw, self.flag, self.ours, self.what = os.fspath(raw), flag, ours, what
        self.where = where(flag, self.raw)
        self.real = check_path(self.raw, flag, want_dir=False)
        if os.path.lexists(self.real) and not ours(self.real):
            raise OutputError(f"{self.where}: exists and is not {what}, so teleobs does not "
                              "overwrite it; remove it or name another file")
        self.created = _make_parents(self.real.parent, self.where)
        try:
            clean_stale(self.real.parent)
            fd, name = tempfile.mkstemp(prefix=_temporary_prefix(self.real),
                                        dir=self.real.parent)
            os.close(fd)
        except OSError as exc:
            _remove_empty(self.created)
            raise OutputError(f"{self.where}: cannot write in {str(self.real.parent)!r}: "
                              f"{why(exc)}") from None
        self.tmp = Path(name)

    def commit(self, text: str) -> Path:
        """Write ``text`` and move it into place (replacing only a file teleobs wrote)."""
        try:
            self.tmp.write_text(text, encoding="utf-8")
            os.chmod(self.tmp, 0o666 & ~_umask())
        except OSError as exc:
            self.discard()
            raise OutputError(f"{self.where}: cannot write: {why(exc)}") from None
        try:
            if check_path(self.raw, self.flag, want_dir=False) != self.real or (
                    os.path.lexists(self.real) and not self.ours(self.real)):
                raise OutputError(f"{self.where}: changed while teleobs was running")
            os.replace(self.tmp, self.real)
        except (OSError, OutputError) as exc:
            kept = self.tmp.with_name(f"{_cut(self.real.name, 200)}.kept-{os.getpid()}")
            os.replace(self.tmp, kept)
            reason = why(exc) if isinstance(exc, OSError) else str(exc)
            raise OutputError(f"{reason}; the result is kept in {str(kept)!r}") from None
        return self.real

    def discard(self) -> None:
        """Remove the temporary file and the (still empty) parents teleobs created."""
        try:
            os.unlink(self.tmp)
        except OSError:
            pass
        _remove_empty(self.created)


# -- standard output ------------------------------------------------------------------------


class StdoutError(Exception):
    """Standard output could not be written (a full device, an I/O error); the `OSError` is
    its ``__cause__``. A closed pipe stays a `BrokenPipeError`."""


class _GuardedStream:
    """A stream whose write errors are `StdoutError`, so that they are told apart from the
    OSErrors of anything else."""

    def __init__(self, stream: Any):
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(why(exc)) from exc

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(why(exc)) from exc

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@contextmanager
def guarded_stdout() -> Iterator[None]:
    """Inside the block, a failed write to ``sys.stdout`` raises `StdoutError`; the block
    ends with a flush, so that a full device shows here and not at interpreter exit."""
    if threading.current_thread() is not threading.main_thread():
        yield  # sys.stdout is shared: only the main thread (the command line) swaps it
        return
    stream = sys.stdout
    if stream is None:
        # closed (`>&-`): refused before any work, as `ls` does; the next file teleobs opened
        # would otherwise become descriptor 1
        raise OutputError("standard output is closed; give it a file (or `>/dev/null`)")
    sys.stdout = _GuardedStream(stream)  # type: ignore[assignment]
    try:
        yield
        sys.stdout.flush()
    finally:
        sys.stdout = stream


def silence_stdout() -> None:
    """Point file descriptor 1 at /dev/null, so that what is still buffered for a stdout that
    failed does not fail again (with a traceback) at interpreter exit."""
    try:
        fd = sys.stdout.fileno()
    except (OSError, ValueError):
        return  # not a real file (e.g. captured in tests): nothing will be flushed to it
    os.dup2(os.open(os.devnull, os.O_WRONLY), fd)


# -- small files ----------------------------------------------------------------------------


def write_atomically(path: Path, text: str) -> None:
    """Write ``path`` through a temporary file and a rename: never half a file."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def to_csv(rows: list[dict[str, Any]]) -> str:
    """CSV with a header line from the first row's keys; None written as an empty field."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return buf.getvalue()


def human_bytes(n: float) -> str:
    """``n`` bytes for a message: ``1 MiB``, ``16 MiB``, ``3.4 GB``."""
    if not math.isfinite(n):
        return "unbounded bytes"
    if n >= 1 << 20 and n % (1 << 20) == 0 and n < 1 << 30:
        return f"{int(n) >> 20} MiB"
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            x = n / size
            return f"{x:.0f} {unit}" if 10 <= x < 1e4 else f"{x:.2g} {unit}"
    return f"{n:.0f} bytes"


def read_bounded(path: str | Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them, read without ever
    holding more than ``limit + 1``; a FIFO or device is refused without blocking. Raises
    ``OSError``, or ``ValueError`` with the reason (not a regular file, too large)."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise ValueError(f"not a regular file ({_file_kind(mode)})")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 16, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    if size > limit:
        raise ValueError(f"larger than the {human_bytes(limit)} limit")
    return b"".join(chunks)


def _file_kind(mode: int) -> str:
    kinds = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
             (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
             (stat.S_ISSOCK, "a socket"))
    return next((name for test, name in kinds if test(mode)), "not a file")


__all__ = ["LOCK", "MARKER", "Interrupted", "Output", "OutputError", "OutputFile",
           "StdoutError", "atomic_dir", "check_lock", "check_path", "clean_stale",
           "foreign_entry", "guarded_stdout", "human_bytes", "owner", "owner_state",
           "prepare_output", "read_bounded", "read_marker", "release_lock", "silence_stdout",
           "take_lock", "to_csv", "write_atomically", "write_marker"]
