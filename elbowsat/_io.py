"""Atomic output: a reader never sees a half-written file, nor a half-written run folder.

:func:`atomic_write` writes one file through a temporary file and a rename. :class:`RunFolder`
does the same for a whole folder: the run is built under a temporary name beside its target and
renamed into place at the end, so that the target holds one complete run or nothing new.
"""

from __future__ import annotations

import errno
import glob
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from elbowsat.exceptions import OutputError

__all__ = ["RunFolder", "atomic_write", "output_file", "remove_entries", "write_json"]


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def output_file(path: str | os.PathLike[str]) -> Path:
    """The file an output path writes: a symlink resolved to its target, which must be a regular file or nothing.

    Every output file of elbowsat goes through here (by :func:`atomic_write`), and a command checks
    its paths with it before any work: a device, a folder, a FIFO or a socket is never replaced.

    Raises:
        OutputError: If the path (or a link's target) exists and is not a regular file.
    """
    given = Path(path)
    target = Path(os.path.realpath(given)) if given.is_symlink() else given
    if target.exists() and not target.is_file():
        kind = "a folder" if target.is_dir() else "not a regular file (a device, a FIFO or a socket)"
        through = f" (the target of the link {given})" if target != given else ""
        raise OutputError(
            f"output path {target}{through} is {kind}: elbowsat writes only over a regular file; choose another path"
        )
    return target


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> Path:
    """Write ``path`` through ``write(file)`` into a temporary file, then rename it into place.

    A symlink is written through (its target is replaced); a path that is not a regular file is
    refused (:func:`output_file`).

    Args:
        path: Destination.
        write: Callable that writes the content to the binary file object it receives.

    Returns:
        The destination path (a link's target).

    Raises:
        OutputError: If the path exists and is not a regular file.
        OSError: On a write error (a full disk, a read-only folder), with ``filename`` the destination,
            not the temporary file.
    """
    target = output_file(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:  # a read-only folder: name the target, not a temporary name
        raise OSError(exc.errno, exc.strerror or str(exc), str(target)) from None
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.filename is None or str(exc.filename) == tmp:
            raise OSError(exc.errno, exc.strerror or str(exc), str(target)) from exc
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def write_json(path: str | os.PathLike[str], content: Any) -> Path:
    """Write ``content`` as indented JSON, atomically."""
    text = json.dumps(content, indent=2, sort_keys=False, allow_nan=True) + "\n"
    return atomic_write(path, lambda handle: handle.write(text.encode()))


#: A folder holding one of these is an elbowsat output, which ``overwrite`` may replace.
OUTPUT_MARKERS = ("metrics.json", "run.npz", "comparison.json")


def _check_replaceable(target: Path) -> None:
    """Refuse to replace a folder that is not an output (the current folder is refused before)."""
    if any(target.iterdir()) and not any((target / name).exists() for name in OUTPUT_MARKERS):
        raise OutputError(
            f"--overwrite refuses to replace {target}: it holds no {', '.join(OUTPUT_MARKERS)}, so it is not an"
            " elbowsat run or comparison; remove it yourself or choose another --out"
        )


def _refuse_the_current_folder(target: Path, given: Path) -> None:
    """Refuse, before any work, an output folder that is the current folder or holds it (``.``, ``""``, ``..``).

    A run is built beside its folder and renamed into place; the current folder cannot be renamed over.
    """
    here = Path.cwd().resolve()
    resolved = target.resolve()
    if resolved == here or resolved in here.parents:
        raise OutputError(
            f"--out {given} holds the current folder (or is it): a run is renamed into place, so"
            " --out must name a folder to create (or to replace with --overwrite), e.g. --out run1"
        )


def remove_entries(directory: Path, names: Iterable[str]) -> None:
    """Remove the files and folders ``names`` of ``directory`` that exist (a table's own, on --overwrite)."""
    for name in names:
        path = directory / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()


def remove_stale(parent: Path, name: str) -> list[Path]:
    """Remove ``.NAME.PID.*.partial`` and ``.old`` folders in ``parent`` whose process ``PID`` is dead.

    A run killed by SIGKILL (or a power loss) leaves its temporary folder; the next run into the
    same parent removes it. A folder of a live process, or one named without a pid (by an older
    elbowsat), is left alone: remove that one by hand.

    Returns:
        The folders removed.
    """
    removed = []
    for path in parent.glob(f".{glob.escape(name)}.*"):
        pid = path.name[len(name) + 2 :].split(".", 1)[0]
        if not (path.name.endswith((".partial", ".old")) and pid.isdigit() and path.is_dir()):
            continue
        try:
            os.kill(int(pid), 0)
            continue  # alive (or another user's): not ours to remove
        except ProcessLookupError:
            pass
        except (PermissionError, OverflowError):
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


class RunFolder:
    """An output folder built under a temporary name beside ``target`` and renamed into place.

    Building it checks, before any work, that ``target`` can be used: it must be absent or an
    empty folder (or any folder with ``overwrite``), and writable, and so must its parent. Write
    the run into :attr:`path`, then call :meth:`commit`. Leaving the ``with`` block without
    committing (an error, an abort) removes the temporary folder and leaves ``target`` as it was.

    The rename decides between concurrent writers: without ``overwrite``, a second writer that
    finds ``target`` taken when it commits fails with :class:`~elbowsat.OutputError` and its
    temporary folder is removed. With ``overwrite`` the old folder is moved aside and deleted as a
    whole, so that no file of the old run remains.

    Args:
        target: The folder the run ends up in.
        overwrite: Replace a non-empty ``target`` as a whole (the CLI's ``--overwrite``). Only a
            folder that holds one of :data:`OUTPUT_MARKERS` (an earlier run or comparison) is
            replaced; never the current folder or one of its parents.

    Raises:
        OutputError: If ``target`` is a file, is not empty (without ``overwrite``), is not an
            output (with ``overwrite``), or it or its parent is not writable.
    """

    def __init__(self, target: str | os.PathLike[str], *, overwrite: bool = False) -> None:
        given = Path(target)
        self.target = Path(os.path.realpath(given)) if given.is_symlink() else given  # written through the link
        self.overwrite = overwrite
        self.committed = False
        target_ = self.target
        _refuse_the_current_folder(target_, given)
        if target_.exists() or target_.is_symlink():
            if not target_.is_dir():
                raise OutputError(f"output path {target_} is a file, not a folder: choose another --out")
            if any(target_.iterdir()) and not overwrite:
                raise OutputError(
                    f"output folder {target_} is not empty: choose another --out, or add --overwrite to replace"
                    " it as a whole"
                )
            if overwrite:
                _check_replaceable(target_)
            if not os.access(target_, os.W_OK | os.X_OK):
                raise OutputError(f"output folder {target_} is not writable: chmod u+w it, or choose another --out")
        parent = target_.absolute().parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            remove_stale(parent, target_.name)
            prefix = f".{target_.name}.{os.getpid()}."  # the pid tells a later run whether its writer is alive
            self.path = Path(tempfile.mkdtemp(prefix=prefix, suffix=".partial", dir=parent))
        except OSError as exc:
            where = exc.filename or parent
            why = f"{where} is a file" if isinstance(exc, (FileExistsError, NotADirectoryError)) else exc.strerror
            raise OutputError(
                f"cannot write output folder {target_}: {why or exc} ({where}); choose another --out"
            ) from exc
        os.chmod(self.path, 0o777 & ~_umask())  # mkdtemp makes 0700

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        if not self.committed:
            self.discard()
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(self.explain(exc)) from exc

    def explain(self, exc: OSError) -> str:
        """A one-line message for a write error inside the folder, naming the target's path."""
        name = str(exc.filename) if exc.filename else str(self.target)
        name = name.replace(str(self.path), str(self.target))
        return f"cannot write {name}: {exc.strerror or exc}; nothing was written to {self.target}"

    def discard(self) -> None:
        """Remove the temporary folder (the target is left as it was)."""
        shutil.rmtree(self.path, ignore_errors=True)

    def commit(self) -> Path:
        """Rename the temporary folder into place and return the target.

        Raises:
            OutputError: Without ``overwrite``, if another writer took the target meanwhile.
        """
        for _ in range(100):
            try:
                os.rename(self.path, self.target)  # onto an absent or empty folder only
                self.committed = True
                return self.target
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR):
                    raise
                if not self.overwrite:
                    self.discard()
                    raise OutputError(
                        f"output folder {self.target} was taken by another run while this one ran: nothing of"
                        " this run was written; choose another --out, or add --overwrite"
                    ) from exc
            prefix = f".{self.target.name}.{os.getpid()}."
            aside = Path(tempfile.mkdtemp(prefix=prefix, suffix=".old", dir=self.path.parent))
            try:
                os.rename(self.target, aside)  # onto the empty folder just reserved
            except FileNotFoundError:  # another writer moved it first
                pass
            shutil.rmtree(aside, ignore_errors=True)
        raise OutputError(f"output folder {self.target} keeps being rewritten by other runs: choose another --out")
