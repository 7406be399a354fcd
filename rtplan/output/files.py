"""Output files: every target checked before any work starts, written so that nothing is ever
half-written, clobbered or left behind.

* :class:`OutputFile` is one file a user names (``-o FILE``). The check refuses a folder, a
  device, a FIFO or a socket, a missing folder and a folder that cannot be written; a symlink
  is followed, so its target is written and the link stays. The file is written to a temporary
  file beside the target and renamed over it: an existing file keeps its mode (and, for root,
  its owner); a new one gets the mode the umask gives.
* :class:`OutputFolder` is a set of files in one folder (``--out DIR``). They are written into
  a staging folder and moved in only when all are done, with SIGINT and SIGTERM held back
  while they move: an interrupted or failed run leaves the previous set or nothing, and no
  temporary files.

Every fault a user can cause is an :class:`~rtplan.mdp.errors.OptionError` naming the option.
"""

from __future__ import annotations

import os
import signal
import stat
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..mdp.errors import OptionError

STAGING_PREFIX = ".rtplan-staging-"
_HELD = {signal.SIGINT, signal.SIGTERM}


def _kind(mode: int) -> str | None:
    """What a non-regular file is, or None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _probe(folder: Path, option: str, shown: str) -> None:
    """Create and remove a file in ``folder``: the only sure test that it can be written."""
    import tempfile
    try:
        handle, name = tempfile.mkstemp(dir=folder, prefix=".rtplan-probe-")
        os.close(handle)
        os.unlink(name)
    except OSError as exc:
        raise OptionError(option, shown, f"cannot write in the folder {str(folder)!r} "
                          f"({exc.strerror or exc})") from None


def _file_target(path: Path, option: str, shown: str) -> Path:
    """The file a write to ``path`` lands in (through symlinks), checked to be writable."""
    target = Path(os.path.realpath(path))
    try:
        info = target.stat()
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise OptionError(option, shown, f"cannot be examined ({exc.strerror or exc})") from None
    if info is not None and (what := _kind(info.st_mode)) is not None:
        raise OptionError(option, shown, f"is {what}, not a file")
    if not target.parent.is_dir():
        raise OptionError(option, shown, f"the folder {str(target.parent)!r} does not exist")
    return target


def _umask() -> int:
    # the umask can only be read by setting it; this runs in the writing thread only
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


def _new_file_mode() -> int:
    return 0o666 & ~_umask()


def write_whole(target: Path, data: bytes, like: Path | None = None,
                durable: bool = False) -> None:
    """Write ``data`` to ``target`` through a temporary file in its folder and a rename, so
    that ``target`` is whole or as it was, and no temporary file is left, even when an
    interrupt lands halfway. The file gets the mode (and owner) of ``like`` if that exists,
    else of ``target`` if it exists, else the umask's; ``durable`` syncs it to the disk
    before the rename (a study's parts, which must survive a crash of the machine)."""
    import tempfile
    handle, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            _copy_mode(stream.fileno(), [p for p in (like, target) if p is not None])
            if durable:
                stream.flush()
                os.fsync(stream.fileno())
        os.replace(name, target)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise


def _copy_mode(fd: int, candidates: list[Path]) -> None:
    _give_mode(lambda mode: os.fchmod(fd, mode), lambda uid, gid: os.fchown(fd, uid, gid),
               candidates)


def _give_mode(set_mode, set_owner, candidates: list[Path]) -> None:
    """The mode (and, for root, the owner) of the first of ``candidates`` that exists; the
    umask's mode if none does."""
    for candidate in candidates:
        try:
            info = candidate.stat()
        except OSError:
            continue
        set_mode(stat.S_IMODE(info.st_mode))
        if os.geteuid() == 0:
            set_owner(info.st_uid, info.st_gid)
        return
    set_mode(_new_file_mode())


def _bytes(data: str | bytes) -> bytes:
    return data.encode("utf-8") if isinstance(data, str) else data


class OutputFile:
    """One output file, checked when made, written by :meth:`write`.

    Parameters
    ----------
    path : str or Path
        What the user gave.
    option : str
        The option's name (for messages), e.g. ``output``.
    """

    def __init__(self, path: str | Path, option: str = "output"):
        shown = str(path)
        if not shown.strip():
            raise OptionError(option, shown, "is empty")
        self.path = Path(path)
        self.option = option
        self.target = _file_target(self.path, option, shown)
        _probe(self.target.parent, option, shown)

    def write(self, data: str | bytes) -> Path:
        """Write the whole file at once (text as UTF-8); returns the path the user gave.
        A failure (a full disk) leaves the previous file and is an OptionError."""
        try:
            write_whole(self.target, _bytes(data))
        except OSError as exc:
            raise OptionError(self.option, str(self.path),
                              f"cannot be written ({exc.strerror or exc})") from None
        return self.path


@contextmanager
def held_signals() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block is done, then take effect as they would have.

    Python runs its signal handlers in the main thread whichever thread the signal reached,
    so the handlers are swapped for ones that only note the signal (outside the main thread
    the block runs unprotected: rtplan writes its outputs from the main thread)."""
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: noted.append(signum))
                for sig in _HELD}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    for signum in noted[:1]:
        handler = previous[signal.Signals(signum)]
        if callable(handler):
            handler(signum, None)
        elif handler == signal.SIG_DFL:
            signal.raise_signal(signum)


class OutputFolder:
    """A set of files written into one folder, all at once or not at all.

    Parameters
    ----------
    path : str or Path
        The folder; it may exist (then files of other names in it are left alone) or not yet
        (its parent must).
    names : iterable of str
        Every file the command may write there. Each is checked now; a name that this run
        does not produce is removed from the folder when the set is committed, so that the
        folder never mixes two runs' files.
    option : str
        The option's name (for messages), e.g. ``out``.

    Use it as a context manager: :meth:`add` each file, then :meth:`commit`; leaving the block
    without committing (an error, an interrupt) discards what was staged.
    """

    def __init__(self, path: str | Path, names: Iterable[str], option: str = "out"):
        shown = str(path)
        if not shown.strip():
            raise OptionError(option, shown, "is empty")
        self.path = Path(path)
        self.option = option
        self.names = tuple(dict.fromkeys(names))
        self.folder = Path(os.path.realpath(self.path))
        try:
            info = self.folder.stat()
        except FileNotFoundError:
            info = None
        except OSError as exc:
            raise OptionError(option, shown, f"cannot be examined ({exc.strerror or exc})") \
                from None
        if info is not None and not stat.S_ISDIR(info.st_mode):
            raise OptionError(option, shown, f"is {_kind(info.st_mode) or 'a file'}, not a folder")
        if info is None and not self.folder.parent.is_dir():
            raise OptionError(option, shown,
                              f"its parent folder {str(self.folder.parent)!r} does not exist")
        self.exists = info is not None
        if self.exists:
            for name in self.names:
                _file_target(self.folder / name, option, f"{shown}/{name}")
        _probe(self.folder if self.exists else self.folder.parent, option, shown)
        self._staging: Path | None = None
        self._added: list[str] = []

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.discard()

    def _stage(self) -> Path:
        if self._staging is None:
            import tempfile
            where = self.folder if self.exists else self.folder.parent
            prefix = STAGING_PREFIX if self.exists else f".{self.folder.name}{STAGING_PREFIX}"
            self._staging = Path(tempfile.mkdtemp(dir=where, prefix=prefix))
        return self._staging

    def add(self, name: str, data: str | bytes) -> Path:
        """Stage one file of the set (text as UTF-8); returns where it will be."""
        if name not in self.names:
            raise ValueError(f"{name!r} is not one of the files declared for {self.path}")
        try:
            staged = self._stage() / name
            staged.write_bytes(_bytes(data))
            os.chmod(staged, _new_file_mode())
        except OSError as exc:
            raise OptionError(self.option, str(self.path),
                              f"cannot write {name} ({exc.strerror or exc})") from None
        if name not in self._added:
            self._added.append(name)
        return self.path / name

    def commit(self) -> list[Path]:
        """Move the staged files in, as one step that interrupts wait for; returns their paths
        as the user named them, in the order they were added."""
        try:
            return self._commit()
        except OSError as exc:
            raise OptionError(self.option, str(self.path),
                              f"cannot move the files in ({exc.strerror or exc})") from None

    def _commit(self) -> list[Path]:
        staging = self._stage()
        with held_signals():
            if not self.exists:
                os.chmod(staging, 0o777 & ~_umask())     # mkdtemp made it 0700
                os.replace(staging, self.folder)
            else:
                for name in self._added:
                    destination = self.folder / name
                    if destination.is_symlink():     # write through the link, keep it
                        write_whole(Path(os.path.realpath(destination)),
                                    (staging / name).read_bytes())
                        (staging / name).unlink()
                    else:
                        _copy_mode_path(staging / name, destination)
                        os.replace(staging / name, destination)
                for name in self.names:
                    if name not in self._added:
                        (self.folder / name).unlink(missing_ok=True)
                staging.rmdir()
            self._staging = None
        return [self.path / name for name in self._added]

    def discard(self) -> None:
        """Remove what was staged (nothing else is touched)."""
        if self._staging is not None:
            import shutil
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None


def _copy_mode_path(staged: Path, destination: Path) -> None:
    """Give the staged file the mode and owner of the file it replaces, if there is one."""
    _give_mode(lambda mode: os.chmod(staged, mode),
               lambda uid, gid: os.chown(staged, uid, gid), [destination])
