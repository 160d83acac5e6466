"""Safe output files: atomic, through symlinks, keeping modes and links, never a device.

Rules for an output path (``-o``, ``--plot``, ``--junit-xml``):

* a regular file (or a new one) is written to a temporary
  ``.STEM.gyrocalc-PID-TOKEN.part`` in the same folder (STEM: the target's name, or for a
  long name a prefix of it and a hash, so that the part's name fits NAME_MAX whenever
  the target's does; TOKEN: 16 random hex digits) and renamed over the target when
  complete: readers see the old file or the new one, never a part; an existing file
  keeps its permission bits (and owner when we may set it);
* a symlink is written *through*: the file it points to is replaced, atomically in that
  file's folder, and the link stays;
* a file with several hard links is rewritten in place once the complete output has been
  made, so that every link sees it (an atomic rename would split the links);
* ``/dev/stdout``, ``/dev/stderr``, ``/dev/fd/N``, character devices (``/dev/null``) and
  fifos are streams: written directly, never replaced; block devices, sockets and
  folders are refused;
* the input file is refused as output (``sweep s.yaml -o s.yaml`` would destroy it), by
  file identity (device and inode: a hard link or symlink to it is the same file);
  :meth:`OutputTarget.same_file` tells whether two outputs are one file;
* an empty name, a name ending in a slash (or ``.``/``..``) and ``-`` are refused: ``-``
  means standard output, which the command line writes itself;
* several outputs of one command are committed together (:class:`Outputs`): each is
  made completely first, and when any fails none is written (streams are written as
  they are made);
* a ``.part`` left by a killed run (SIGKILL cannot be caught) is removed on the next
  write to the same target, and reported, only when it is ours: its name matches the
  exact pattern above for this target, it is a regular file (not a symlink) owned by
  the current user, and the process whose PID it records is gone. Look-alikes
  (``.out.json.999999.my-notes.part``) are left alone.

Text is written as UTF-8; a character that UTF-8 cannot encode (a lone surrogate, as
Python gives the undecodable bytes of a file name) is written as a backslash escape.
Write errors (ENOSPC, EIO, EACCES) become one-line :class:`~gyrocalc.errors.GyrocalcError`.
This module prints nothing; :attr:`Outputs.notes` says what was cleaned up.
"""

from __future__ import annotations

import hashlib
import os
import re
import secrets
import shutil
import stat
from dataclasses import dataclass, field
from pathlib import Path

from .errors import GyrocalcError

__all__ = ["OutputTarget", "resolve_output", "Outputs", "write_atomic", "stale_parts", "part_stem", "display_name"]

_STREAM_PREFIXES = ("/dev/stdout", "/dev/stderr", "/dev/fd/", "/proc/self/fd/")

#: a target name longer than this many bytes is shortened in its part's name (the rest of
#: a part's name, ``.`` + ``.gyrocalc-PID-TOKEN.part``, is at most 43 bytes: 200 + 43 < 255)
_STEM_MAX_BYTES = 200
#: bytes of a long name kept in front of its hash
_STEM_PREFIX_BYTES = 180
_PART_TAG = "gyrocalc"
_TOKEN_HEX = 16
#: text files: UTF-8, and a lone surrogate (an undecodable byte of a file name) as an escape
_TEXT_ERRORS = "backslashreplace"


@dataclass(frozen=True)
class OutputTarget:
    """Where an output goes.

    Attributes
    ----------
    given : str
        The path as given (for messages).
    path : Path
        The file to write: ``given`` with symlinks resolved.
    kind : str
        ``file`` (an existing regular file), ``new`` (no file yet) or ``stream``
        (written directly: standard streams, character devices, fifos).
    mode : int or None
        Permission bits of an existing file.
    ident : tuple of int or None
        ``(st_dev, st_ino)`` of an existing file (what :meth:`same_file` compares);
        ``None`` for a new file or a named standard stream.
    """

    given: str
    path: Path
    kind: str
    mode: int | None = None
    uid: int | None = None
    gid: int | None = None
    links: int = 1
    option: str = "-o"
    #: the existing file's (st_dev, st_ino); ``None`` for a new file
    ident: tuple | None = None

    def fail(self, why: str) -> GyrocalcError:
        return GyrocalcError(f"{self.option} {self.given}: {why}")

    def same_file(self, other: "OutputTarget") -> bool:
        """Whether ``self`` and ``other`` are one file.

        Existing files are compared by device and inode (a hard link, a symlink or
        another path to the same file is the same file); a new file by its resolved
        path (symlinks in its folders resolved).
        """
        if self.ident is not None and other.ident is not None:
            return self.ident == other.ident
        if self.ident is not None or other.ident is not None:
            return False
        return os.path.normcase(str(self.path)) == os.path.normcase(str(other.path))


def resolve_output(path, option: str = "-o", inputs=()) -> OutputTarget:
    """Check an output path before any work and say how it will be written.

    Parameters
    ----------
    path : str or os.PathLike
        The output's name.
    option : str
        The option that gave it (for messages).
    inputs : sequence of str or os.PathLike
        The command's input files: an output that is one of them (by device and inode)
        is refused.

    Raises
    ------
    GyrocalcError
        For an empty name, ``-``, a name ending in a slash, ``.`` or ``..``, a folder, a
        block device or socket, a missing folder, or an input file.
    """
    given = os.fspath(path)
    if isinstance(given, bytes):
        given = os.fsdecode(given)
    _check_file_name(given, option)
    if given.startswith(_STREAM_PREFIXES) or given == "/dev/null":
        return OutputTarget(given, Path(given), "stream", option=option)
    real = Path(os.path.realpath(given))
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise GyrocalcError(f"{option} {given}: {exc.strerror}") from None
    if st is None:
        if not real.parent.is_dir():
            raise GyrocalcError(f"{option} {given}: no such folder {str(Path(given).parent)!r}")
        return OutputTarget(given, real, "new", option=option)
    if stat.S_ISDIR(st.st_mode):
        raise GyrocalcError(f"{option} {given}: is a directory, expected a file name")
    _refuse_inputs(real, inputs, given=given, option=option)
    return _existing_target(given, real, st, option)


def _check_file_name(given: str, option: str) -> None:
    """Refuse a name that cannot be an output file: empty, ``-``, a folder's name.

    Raises
    ------
    GyrocalcError
        For an empty name, ``-`` (standard output), a name ending in a slash, ``.`` or ``..``.
    """
    if given == "":
        raise GyrocalcError(f"{option} '': an empty file name; give a file name")
    if given == "-":
        raise GyrocalcError(f"{option} -: '-' means standard output, which the command line writes; "
                            "give a file name")
    seps = (os.sep, os.altsep) if os.altsep else (os.sep,)
    if given.endswith(seps):
        raise GyrocalcError(f"{option} {given}: ends with a slash, which names a folder; expected a file name")
    if os.path.basename(given) in (".", ".."):
        raise GyrocalcError(f"{option} {given}: names a folder; expected a file name")


def _refuse_inputs(real: Path, inputs, *, given: str, option: str) -> None:
    """Refuse an existing output ``real`` that is one of the command's ``inputs`` (by file identity).

    ``None`` and ``-`` (standard input) among ``inputs`` are skipped; an input that
    cannot be compared (missing, unreadable) is not the output.
    """
    for inp in inputs:
        if inp is None or str(inp) == "-":
            continue
        try:
            same = os.path.samefile(real, inp)
        except OSError:
            same = False
        if same:
            raise GyrocalcError(f"{option} {given}: is the input file {inp}; write the output to another file")


def _existing_target(given: str, real: Path, st: os.stat_result, option: str) -> OutputTarget:
    """The target of an existing output ``real`` (``given`` as named) with status ``st``.

    A character device or fifo is a stream, a regular file is replaced keeping its
    mode, owner and links; block devices, sockets and other files are refused.
    """
    if stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode):
        return OutputTarget(given, real, "stream", option=option, ident=(st.st_dev, st.st_ino))
    if not stat.S_ISREG(st.st_mode):
        kind = "a block device" if stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) \
            else "not a regular file"
        raise GyrocalcError(f"{option} {given}: is {kind}; output goes to regular files, fifos and character "
                            "devices such as /dev/null")
    return OutputTarget(given, real, "file", stat.S_IMODE(st.st_mode), st.st_uid, st.st_gid, st.st_nlink,
                        option=option, ident=(st.st_dev, st.st_ino))


#: what a terminal or a report must not show raw: C0 and C1 controls, DEL, lone surrogates
_UNSHOWABLE = re.compile("[\x00-\x1f\x7f-\x9f\ud800-\udfff]")


def _escape(m) -> str:
    c = ord(m.group())
    if 0xDC80 <= c <= 0xDCFF:  # surrogateescape: the undecodable byte c - 0xDC00
        return f"\\x{c - 0xDC00:02x}"
    return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"


def escape_characters(text: str, pattern: re.Pattern = _UNSHOWABLE) -> str:
    """``text`` with every character ``pattern`` matches written as a backslash escape.

    A lone surrogate that stands for an undecodable byte (Python's surrogateescape: a
    file name ``b'design-\\xff.yaml'`` is ``'design-\\udcff.yaml'``) becomes that byte's
    escape ``\\xff``, any other character above U+00FF ``\\uHHHH``, the rest ``\\xNN``.
    The default pattern matches what a terminal must not receive raw (C0 and C1
    controls, DEL: ``\\x1b`` would drive it) and what UTF-8 cannot encode (lone surrogates).
    """
    return pattern.sub(_escape, text)


def display_name(name) -> str:
    """A file name as reports and tables show it: printable and encodable in UTF-8
    (:func:`escape_characters`); any other name is returned as it is."""
    return escape_characters(os.fsdecode(name) if isinstance(name, bytes) else str(name))


def _block_signals():
    import signal
    import threading

    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        return None
    sigs = {getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)}
    return signal.pthread_sigmask(signal.SIG_BLOCK, sigs)


def _unblock_signals(old) -> None:
    import signal

    if old is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists; a PID beyond the system's range counts as alive
    (so that a part naming it, which this tool cannot have made, is left alone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, ValueError, OSError):
        return True
    return True


def part_stem(name: str) -> str:
    """The target's part of its temporary files' names (``.STEM.gyrocalc-PID-TOKEN.part``).

    ``name`` itself when it has at most :data:`_STEM_MAX_BYTES` bytes; else its first
    :data:`_STEM_PREFIX_BYTES` bytes (whole characters), ``~`` and 16 hex digits of its
    SHA-256, so that the part's name fits NAME_MAX (255 bytes) for any valid target name
    and is the same on every run (the clean-up finds it).
    """
    raw = os.fsencode(name)
    if len(raw) <= _STEM_MAX_BYTES:
        return name
    prefix, size = [], 0
    for ch in name:
        n = len(os.fsencode(ch))
        if size + n > _STEM_PREFIX_BYTES:
            break
        prefix.append(ch)
        size += n
    return "".join(prefix) + "~" + hashlib.sha256(raw).hexdigest()[:16]


def _part_pattern(path: Path) -> re.Pattern:
    """The exact names of ``path``'s temporary files; group 1 is the writer's PID."""
    return re.compile(re.escape(f".{part_stem(path.name)}.{_PART_TAG}-") + r"([1-9][0-9]{0,9})-[0-9a-f]{%d}\.part"
                      % _TOKEN_HEX)


def _part_name(path: Path) -> str:
    return f".{part_stem(path.name)}.{_PART_TAG}-{os.getpid()}-{secrets.token_hex(_TOKEN_HEX // 2)}.part"


def stale_parts(path: Path) -> list[Path]:
    """Temporary ``.part`` files of ``path`` left by a run that is gone.

    Only files this module made are returned: the name is exactly
    ``.STEM.gyrocalc-PID-TOKEN.part`` for this ``path`` (see :func:`part_stem`), the entry
    is a regular file (not a symlink) owned by the current user, and PID is not this
    process and not alive. Anything else (``.out.json.999999.my-notes.part``) is left alone.
    """
    path = Path(path)
    out = []
    pattern = _part_pattern(path)
    uid = os.getuid() if hasattr(os, "getuid") else None
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return out
    for e in entries:
        m = pattern.fullmatch(e.name)
        if m is None:
            continue
        try:
            st = e.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode) or (uid is not None and st.st_uid != uid):
            continue
        pid = int(m.group(1))
        if pid != os.getpid() and not _pid_alive(pid):
            out.append(Path(e.path))
    return out


def _make_part(folder: Path, path: Path) -> tuple[int, str]:
    """Create a new temporary file for ``path`` in ``folder`` (0600, never an existing one)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = os.path.join(folder, _part_name(path))
        try:
            return os.open(tmp, flags, 0o600), tmp
        except FileExistsError:
            continue
    raise FileExistsError(17, "no free temporary file name", str(folder))  # pragma: no cover


@dataclass
class _Staged:
    target: OutputTarget
    tmp: str


@dataclass
class Outputs:
    """Outputs of one command, committed together.

    Use as a context manager: :meth:`write` makes each output completely (in a
    temporary file), leaving the return commits them all, an exception removes them
    all and leaves every target as it was::

        with Outputs() as out:
            out.write(resolve_output("rows.csv"), writer)
            out.write(resolve_output("bits.png", "--plot"), plot_writer, binary=True)
    """

    notes: list = field(default_factory=list)
    _staged: list = field(default_factory=list)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.commit()
        else:
            self.abort()
        return False

    def write(self, target: OutputTarget, writer, *, binary: bool = False) -> None:
        """Make ``target``'s content with ``writer(fh)`` in a temporary file."""
        if target.kind == "stream":  # written directly: a stream cannot be replaced or staged
            try:
                with open(target.path, "wb" if binary else "w", encoding=None if binary else "utf-8",
                          errors=None if binary else _TEXT_ERRORS, newline=None if binary else "") as fh:
                    writer(fh)
            except OSError as exc:
                raise target.fail(f"cannot write: {exc.strerror or exc}") from None
            return
        folder = target.path.parent
        for old in stale_parts(target.path):
            try:
                old.unlink()
                self.notes.append(f"removed {old}, left by an interrupted run")
            except OSError as exc:
                self.notes.append(f"{old} is left by an interrupted run and cannot be removed: {exc.strerror}")
        try:
            fd, tmp = _make_part(folder, target.path)
        except OSError as exc:
            raise target.fail(f"cannot write here: {exc.strerror}") from None
        self._staged.append(_Staged(target, tmp))
        try:
            with (os.fdopen(fd, "wb") if binary else
                  os.fdopen(fd, "w", encoding="utf-8", errors=_TEXT_ERRORS, newline="")) as fh:
                writer(fh)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            self.abort()
            raise target.fail(f"cannot write: {exc.strerror or exc}") from None

    def commit(self) -> None:
        """Put every staged output in place (each by one rename).

        SIGINT, SIGTERM and SIGHUP are held back while the outputs go in place, so
        that a signal cannot leave some of them new and some old; one that arrives
        meanwhile is delivered after.
        """
        blocked = _block_signals()
        try:
            for s in self._staged:
                self._commit_one(s)
        except OSError as exc:
            self.abort()
            raise s.target.fail(f"cannot write: {exc.strerror or exc}") from None
        finally:
            _unblock_signals(blocked)
        self._staged.clear()

    def _commit_one(self, s: _Staged) -> None:
        t = s.target
        if t.links > 1:
            # a file with several links is rewritten in place, so that all of them see
            # the new content (the complete output exists before the target is touched)
            with open(s.tmp, "rb") as src, open(t.path, "r+b") as dst:
                dst.truncate(0)
                shutil.copyfileobj(src, dst, 1 << 20)
                dst.flush()
                os.fsync(dst.fileno())
            os.unlink(s.tmp)
            return
        if t.mode is not None:
            os.chmod(s.tmp, t.mode)
            if (t.uid, t.gid) != (os.getuid(), os.getgid()):
                try:
                    os.chown(s.tmp, t.uid, t.gid)
                except OSError:
                    pass  # not ours to give away: the new file is ours, with the old mode
        else:
            # the part is created 0600; give it the permissions a plain open() would
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(s.tmp, 0o666 & ~umask)
        os.replace(s.tmp, t.path)

    def abort(self) -> None:
        """Remove every staged temporary file; the targets are untouched."""
        for s in self._staged:
            try:
                os.unlink(s.tmp)
            except FileNotFoundError:
                pass
        self._staged.clear()


def write_atomic(path, text: str | None = None, *, writer=None, binary: bool = False, option: str = "-o",
                 inputs=()) -> list[str]:
    """Write one output file safely (see the module's rules); returns notes on cleanup."""
    target = resolve_output(path, option, inputs)
    if writer is None:
        def writer(fh):
            fh.write(text)
    with Outputs() as out:
        out.write(target, writer, binary=binary)
    return out.notes
