"""All-or-nothing output: staged temporaries, renamed last; refusal to overwrite an input.

Every file vicopt writes goes through this module.

- :func:`atomic_path` / :func:`write_text_atomic`: one file, written to a temporary beside its
  destination and renamed onto it (``os.replace`` is atomic on POSIX), so a reader sees the old
  file or the complete new one, never a part.
- :class:`OutputSet`: several files (and directories) of one command, all or nothing. Each is
  staged beside its destination; when the block succeeds every destination is checked, then
  each is renamed into place. A failing rename undoes the earlier ones (previous files are
  kept as hard links until the set is complete), so the old set or the new set is on disk,
  never a mix.
- :func:`refuse_overwriting_inputs`: an output that is the same file as an input (same path,
  a symbolic link to it, or a hard link of it) is refused before anything is computed.

Temporaries are named ``.<destination name>.vicopt-<pid>-<random>.<kind>`` (kind ``tmp`` for a
staged file or directory, ``old`` for the previous version kept during a commit). A run killed
by SIGKILL cannot remove its own; the next run writing into the same directory removes every
such entry whose process is gone (:func:`clean_stale`). A kept ``old`` directory whose
destination is missing (killed between the two renames of a directory swap) is put back.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import shutil
import signal
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Literal, Optional, Sequence, Tuple, Union

from .errors import InputError, raise_if_signalled

#: Signals held back while a commit renames files into place (delivered right after it).
_COMMIT_SIGNALS = {signal.SIGTERM, signal.SIGHUP, signal.SIGINT}


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Block the termination signals for the few renames of a commit, so that a commit is
    never cut half way by a signal's exception; a signal already received (recorded by the
    CLI even when a library swallowed its exception) refuses the commit instead."""
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, _COMMIT_SIGNALS)
    except (AttributeError, OSError, ValueError):  # pragma: no cover (no pthread_sigmask)
        old = None
    try:
        raise_if_signalled()
        yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

PathLike = Union[str, Path]

_STALE = re.compile(r"^\.(?P<dest>.+)\.vicopt-(?P<pid>\d+)-[0-9a-f]{8}\.(?P<kind>tmp|old)$")
_cleaned: set = set()


class OutputError(InputError):
    """An output that cannot be written (read-only directory, full disk, a directory where a
    file is due, an input named as output). Exit status 2, one line."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temp_name(dest: Path, kind: str = "tmp") -> Path:
    """A fresh temporary name beside ``dest`` in this module's naming."""
    return dest.parent / f".{dest.name}.vicopt-{os.getpid()}-{secrets.token_hex(4)}.{kind}"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()


def clean_stale(directory: PathLike, force: bool = False) -> List[str]:
    """Remove temporaries of our naming in ``directory`` left by processes that no longer run.

    Returns the names removed (or restored). Each directory is scanned once per process unless
    ``force``.
    """
    d = Path(directory)
    key = str(d.resolve()) if d.exists() else str(d)
    if key in _cleaned and not force:
        return []
    _cleaned.add(key)
    done: List[str] = []
    try:
        entries = list(os.scandir(d))
    except OSError:
        return done
    for e in entries:
        m = _STALE.match(e.name)
        if not m or _pid_alive(int(m.group("pid"))):
            continue
        path = d / e.name
        dest = d / m.group("dest")
        try:
            if m.group("kind") == "old" and not os.path.lexists(dest):
                os.rename(path, dest)  # killed mid-swap: the previous version goes back
            else:
                _remove(path)
            done.append(e.name)
        except OSError:
            pass
    return done


def _as_output_error(path: PathLike, exc: OSError, option: str = "-o") -> OutputError:
    why = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        why = "no space left on device"
    return OutputError(option, str(path), f"cannot be written ({why})")


# ------------------------------------------------------------------ input == output
def _stat(path: Path) -> Optional[os.stat_result]:
    try:
        return os.stat(path)
    except OSError:
        return None


def refuse_overwriting_inputs(inputs: Iterable[Optional[PathLike]], outputs: Iterable[Tuple[str, Optional[PathLike]]],
                              directories: Iterable[Tuple[str, Optional[PathLike], Sequence[str]]] = ()) -> None:
    """Raise :class:`OutputError` when an output is an input.

    Two paths are the same when they resolve to the same path or to the same file (device and
    inode: symbolic and hard links).

    Parameters
    ----------
    inputs : iterable of path or None
        Paths read by the command (None entries ignored).
    outputs : iterable of (str, path or None)
        (option, path) of the files it writes.
    directories : iterable of (str, path or None, sequence of str), optional
        (option, directory, names) of the directories it writes into with the file names it will
        put there (a trailing ``*`` matches any name with that prefix, for outputs whose names
        depend on the run; a trailing ``/`` any path below that subdirectory).

    Raises
    ------
    OutputError
        Naming the option and the path.
    """
    ins = []
    for p in inputs:
        if p is None:
            continue
        path = Path(p)
        ins.append((path, path.resolve(), _stat(path)))

    def same(out: Path) -> Optional[Path]:
        r = out.resolve()
        st = _stat(out)
        for path, res, ist in ins:
            if r == res:
                return path
            if st is not None and ist is not None and (st.st_dev, st.st_ino) == (ist.st_dev, ist.st_ino):
                return path
        return None

    for option, p in outputs:
        if p is None:
            continue
        hit = same(Path(p))
        if hit is not None:
            raise OutputError(option, str(p), f"is the input {str(hit)!r}; refusing to overwrite an input")
    for option, d, names in directories:
        if d is None:
            continue
        base = Path(d)
        hit = same(base)
        if hit is not None:
            raise OutputError(option, str(d), f"is the input {str(hit)!r}; refusing to overwrite an input")
        for path, res, _ in ins:  # any input inside the directory under a name we write
            for name in names:
                if name.endswith("/"):
                    if (base.resolve() / name[:-1]) in res.parents:
                        raise OutputError(option, str(d), f"would overwrite the input {str(path)!r}")
                elif name.endswith("*"):
                    if res.parent == base.resolve() and res.name.startswith(name[:-1]):
                        raise OutputError(option, str(d), f"would overwrite the input {str(path)!r}")
                elif same(base / name) is not None:
                    raise OutputError(option, str(d), f"would overwrite the input {str(path)!r} ({name})")


# ------------------------------------------------------------------ one file
def _prepare_parent(dest: Path, option: str = "-o") -> List[Path]:
    """Create the parent directories of ``dest``; return those created (outermost first)."""
    created: List[Path] = []
    p = dest.parent
    while not p.exists() and p != p.parent:
        created.append(p)
        p = p.parent
    created.reverse()
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise OutputError(option, str(dest), "a component of its directory is not a directory") from None
    except OSError as exc:
        raise _as_output_error(dest, exc, option) from None
    if not dest.parent.is_dir():
        raise OutputError(option, str(dest), f"{str(dest.parent)!r} is not a directory")
    clean_stale(dest.parent)
    return created


def _remove_created(dirs: List[Path]) -> None:
    """Remove directories this run created, innermost first, if they are still empty."""
    for d in reversed(dirs):
        with contextlib.suppress(OSError):
            d.rmdir()


def _check_file_dest(dest: Path, option: str = "-o") -> None:
    if dest.is_dir():
        raise OutputError(option, str(dest), "is a directory (a file is written here)")


@contextlib.contextmanager
def atomic_path(path: PathLike, option: str = "-o") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block succeeds.

    ``option`` names the command-line option of ``path`` in error messages.
    """
    dest = Path(path)
    _check_file_dest(dest, option)
    created = _prepare_parent(dest, option)
    tmp = temp_name(dest)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 & ~_umask())
        os.close(fd)
    except OSError as exc:
        _remove_created(created)
        raise _as_output_error(dest, exc, option) from None
    try:
        yield tmp
        _check_file_dest(dest, option)
        with _signals_held():
            try:
                os.replace(tmp, dest)
            except OSError as exc:
                raise _as_output_error(dest, exc, option) from None
    except OSError as exc:
        _remove(tmp)
        _remove_created(created)
        raise _as_output_error(dest, exc, option) from None
    except BaseException:
        _remove(tmp)
        _remove_created(created)
        raise


def write_text_atomic(path: PathLike, text: str, option: str = "-o") -> None:
    """Write text to a file through a staged temporary renamed into place.

    Parameters
    ----------
    path : str or Path
        Destination file.
    text : str
        Content, written as UTF-8.
    option : str, optional
        The command-line option named in errors.

    Raises
    ------
    OutputError
        The destination cannot be written; ``path`` keeps its old content.
    """
    with atomic_path(path, option) as tmp:
        tmp.write_text(text, encoding="utf-8")


# ------------------------------------------------------------------ a set of outputs
class OutputSet:
    """The outputs of one command, committed together or not at all.

    Use as a context manager::

        with OutputSet(inputs=[problem_path]) as out:
            out.write_text("a.csv", text)
            fig.savefig(out.file("b.png"))
            bag = out.directory("bag")      # an empty staged directory
        # here every destination holds the new version (or, on an exception, the old one)

    Parameters
    ----------
    inputs : paths
        Files the command read; a destination that is one of them is refused.
    """

    def __init__(self, inputs: Iterable[Optional[PathLike]] = ()):
        self.inputs = [p for p in inputs if p is not None]
        self._staged: Dict[Path, Tuple[Path, str, str]] = {}
        self._scratch: List[Path] = []
        self._created: List[Path] = []

    # staging ---------------------------------------------------------------
    def _stage(self, dest: PathLike, kind: str, option: str) -> Tuple[Path, Path]:
        d = Path(dest)
        refuse_overwriting_inputs(self.inputs, [(option, d)])
        if d in self._staged:
            raise ValueError(f"output {d} staged twice")
        if kind == "file":
            _check_file_dest(d, option)
        elif d.exists() and not d.is_dir():
            raise OutputError(option, str(d), "exists and is not a directory (a directory is written here)")
        self._created += _prepare_parent(d, option)
        return d, temp_name(d)

    def file(self, dest: PathLike, option: str = "-o") -> Path:
        """A staged path for the file ``dest`` (the caller writes it)."""
        d, tmp = self._stage(dest, "file", option)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 & ~_umask())
            os.close(fd)
        except OSError as exc:
            raise _as_output_error(d, exc, option) from None
        self._staged[d] = (tmp, "file", option)
        return tmp

    def write_text(self, dest: PathLike, text: str, option: str = "-o") -> Path:
        """Stage text for the file ``dest``.

        Parameters
        ----------
        dest : str or Path
            Destination file, renamed into place by :meth:`commit`.
        text : str
            Content, written as UTF-8.
        option : str, optional
            The command-line option named in errors.

        Returns
        -------
        Path
            The staged temporary.
        """
        tmp = self.file(dest, option)
        try:
            tmp.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise _as_output_error(dest, exc, option) from None
        return tmp

    def directory(self, dest: PathLike, option: str = "-o") -> Path:
        """A staged, empty directory for the directory ``dest``; replaces ``dest`` as a whole."""
        d, tmp = self._stage(dest, "dir", option)
        try:
            os.mkdir(tmp, 0o777 & ~_umask())
        except OSError as exc:
            raise _as_output_error(d, exc, option) from None
        self._staged[d] = (tmp, "dir", option)
        return tmp

    def scratch(self, near: PathLike) -> Path:
        """A private work directory beside ``near`` (in this module's naming), removed at the end."""
        d = Path(near)
        self._created += _prepare_parent(d)
        tmp = temp_name(d)
        try:
            os.mkdir(tmp, 0o700)
        except OSError as exc:
            raise _as_output_error(d, exc) from None
        self._scratch.append(tmp)
        return tmp

    # commit ----------------------------------------------------------------
    def _drop_scratch(self) -> None:
        for tmp in self._scratch:
            _remove(tmp)
        self._scratch.clear()

    def discard(self) -> None:
        """Remove every staged output, scratch directory and created parent: nothing is committed."""
        for tmp, _, _ in self._staged.values():
            _remove(tmp)
        self._staged.clear()
        self._drop_scratch()
        _remove_created(self._created)
        self._created.clear()

    def commit(self) -> None:
        """Rename every staged output into place, or none of them (none once a termination
        signal was received: :func:`vicopt.errors.raise_if_signalled`)."""
        with _signals_held():
            self._commit()

    def _commit(self) -> None:
        items = list(self._staged.items())
        for dest, (tmp, kind, option) in items:  # every check before the first rename
            refuse_overwriting_inputs(self.inputs, [(option, dest)])
            if kind == "file":
                _check_file_dest(dest, option)
            elif dest.exists() and not dest.is_dir():
                raise OutputError(option, str(dest), "exists and is not a directory")
            if not os.path.lexists(tmp):
                raise OutputError(option, str(dest), "its staged temporary disappeared")
        placed: List[Tuple[Path, Optional[Path], str]] = []
        current = "-o"
        backup: Optional[Path] = None
        try:
            for dest, (tmp, kind, current) in items:  # noqa: B007 (current names the failing option below)
                backup = None
                if kind == "file":
                    if os.path.lexists(dest):
                        backup = temp_name(dest, "old")
                        try:
                            os.link(dest, backup, follow_symlinks=False)
                        except OSError:
                            shutil.copy2(dest, backup, follow_symlinks=False)
                    os.replace(tmp, dest)
                else:
                    if os.path.lexists(dest):
                        backup = temp_name(dest, "old")
                        os.rename(dest, backup)
                    try:
                        os.rename(tmp, dest)
                    except OSError:
                        if backup is not None:
                            os.rename(backup, dest)
                        raise
                placed.append((dest, backup, kind))
        except OSError as exc:
            if backup is not None and (not placed or placed[-1][1] != backup):
                _remove(backup)  # the failing item's own copy of the previous file (still in place)
            for dest, backup, kind in reversed(placed):  # undo: the old set comes back
                with contextlib.suppress(OSError):
                    if backup is None:
                        _remove(dest)
                    elif kind == "file":
                        os.replace(backup, dest)
                    else:
                        _remove(dest)
                        os.rename(backup, dest)
            self.discard()
            raise _as_output_error(exc.filename or "(output)", exc, current) from None
        for _, backup, _ in placed:
            if backup is not None:
                _remove(backup)
        self._staged.clear()
        self._drop_scratch()
        self._created.clear()

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, exc_type, exc, tb) -> Literal[False]:
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.discard()
                raise
        else:
            self.discard()
        if isinstance(exc, OSError) and not isinstance(exc, InputError):
            raise _as_output_error(exc.filename or "(output)", exc) from None
        return False
