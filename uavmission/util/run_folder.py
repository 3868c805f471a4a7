"""One run folder writer: a folder always holds exactly one run.

:class:`RunFolder` is a context manager::

    with RunFolder(outdir, force=force) as run:    # locks OUTDIR, makes the temporary folder
        write(run.path / "trajectory.csv", ...)    # every file of the run goes in run.path
        ...
    # here OUTDIR is the new run (completed, interrupted or failed)

- **Fresh folder.**  The run is written into a new temporary folder beside OUTDIR,
  ``OUTDIR.parent/.NAME.run-PID-RANDOM``; when the block ends (normally, by a stop signal or
  by an exception) the folder is moved into place, replacing the previous OUTDIR whole.  A
  run killed with SIGKILL leaves its temporary folder (with ``run.mcap.partial``, which
  ``uavmission report --salvage`` reads) and the previous run untouched;
  :func:`leftover_runs` lists such folders.  Bad input (``InputError``) found after the
  folder was opened discards the temporary folder: nothing ran, the previous run stays.
- **Replacing a run replaces everything in it.**  What was derived from the previous run
  (``report/``, exported ``mission.plan``, any other file in the folder) goes with it.
- **Not a run folder.**  ``OUTDIR`` that exists and is not empty but is not recognised as a
  run folder (:func:`is_run_folder`) is refused with ``InputError`` unless ``force=True``;
  with ``force`` it is replaced too (moved aside, then removed).
- **One writer.**  ``fcntl.flock`` on ``OUTDIR.parent/.NAME.lock`` (holding the owner's pid)
  refuses a second run into the same OUTDIR while one is running: ``InputError`` naming the
  running process.  The lock file is removed when the run closes.
- **OS errors** (read-only parent, disk full, permission denied) while creating, writing
  or moving the folder become one :class:`uavmission.errors.OutputError`: those of
  :meth:`RunFolder.open`, :meth:`RunFolder.write_text` and :meth:`RunFolder.close`, and an
  ``OSError`` that leaves the ``with`` block (after the folder was moved into place).

Use :func:`refuse_run_files` before writing an export or a report: a path that is one of a
run folder's own files is refused.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import secrets
import shutil
import tempfile
from pathlib import Path
from types import TracebackType

from uavmission.errors import InputError, OutputError, Problem
from uavmission.util.atomic import atomic_write_bytes
from uavmission.util.signals import shield

#: The files a run writes at the top of its folder (the run's own files).
RUN_FILES: tuple[str, ...] = ("trajectory.csv", "summary.json", "run.mcap", "mission.yaml")
MCAP_PARTIAL = "run.mcap.partial"
_MCAP_MAGIC = b"\x89MCAP0\r\n"
# Keys every summary.json of plan, simulate and search-and-track has.
_SUMMARY_KEYS = frozenset({"mission", "steps", "planned_steps", "files"})


def _problem(path: Path, message: str) -> InputError:
    return InputError(Problem(str(path), message, "output"))


def _is_mcap(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(len(_MCAP_MAGIC)) == _MCAP_MAGIC
    except OSError:
        return False


def _is_our_summary(path: Path) -> bool:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.keys() >= _SUMMARY_KEYS


def is_run_folder(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` is a folder a uavmission run wrote.

    Recognised by its files: a ``summary.json`` with the keys every run's summary has, or a
    ``run.mcap`` (or ``run.mcap.partial``, a killed run) that is an MCAP file.

    Parameters
    ----------
    path
        A folder.

    Returns
    -------
    bool
    """
    folder = Path(path)
    if not folder.is_dir():
        return False
    return (
        _is_our_summary(folder / "summary.json")
        or _is_mcap(folder / "run.mcap")
        or _is_mcap(folder / MCAP_PARTIAL)
    )


def refuse_run_files(path: str | os.PathLike[str], option: str = "--output") -> None:
    """Refuse to write ``path`` if it is one of a run folder's own files.

    Exports and reports call this for every file they are about to write: e.g.
    ``export-waypoints RUN -o RUN/trajectory -f csv`` would otherwise overwrite the run's
    ``trajectory.csv``.

    Parameters
    ----------
    path
        The file about to be written.
    option
        The option that chose the path (named in the error).

    Raises
    ------
    InputError
        ``path`` is ``trajectory.csv``, ``summary.json``, ``run.mcap``, ``run.mcap.partial``
        or ``mission.yaml`` in a run folder (followed through symbolic links).
    """
    target = Path(path)
    resolved = target.resolve()
    if resolved.name in (*RUN_FILES, MCAP_PARTIAL) and is_run_folder(resolved.parent):
        raise InputError(Problem(
            "command line", f"{target} is the run's own {resolved.name} in "
            f"{resolved.parent}; choose another name", option))


def leftover_runs(outdir: str | os.PathLike[str]) -> list[Path]:
    """Temporary folders beside ``outdir`` left by runs that were killed (their process is
    gone), oldest first; ``uavmission report --salvage FOLDER`` reads them.

    Parameters
    ----------
    outdir
        The run folder.

    Returns
    -------
    list[Path]
    """
    target = Path(outdir).resolve()
    found = []
    for entry in target.parent.glob(f".{target.name}.run-*"):
        pid_text = entry.name[len(f".{target.name}.run-"):].split("-", 1)[0]
        if entry.is_dir() and pid_text.isdigit() and not _alive(int(pid_text)):
            found.append(entry)
    return sorted(found, key=lambda p: p.stat().st_mtime)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunFolder:
    """Writes one run into ``outdir``: locked, into a fresh temporary folder, moved into
    place at the end (see the module docstring).

    Parameters
    ----------
    outdir
        The run folder to write (created, with its parents, if missing).  A symbolic link
        is followed: the run replaces the folder it points to.
    force
        Replace ``outdir`` even if it is a non-empty folder that is not a run folder.

    Attributes
    ----------
    outdir
        The final folder (resolved).
    path
        The temporary folder every file of the run is written into (valid while open).
    closed
        True after :meth:`close` or :meth:`discard`.

    Examples
    --------
    >>> with RunFolder("out/ex1") as run:                       # doctest: +SKIP
    ...     (run.path / "summary.json").write_text("{}")
    >>> RunFolder("out/ex1").open()                             # doctest: +SKIP
    """

    def __init__(self, outdir: str | os.PathLike[str], *, force: bool = False) -> None:
        self.requested = Path(outdir)
        self.outdir = self.requested.resolve()
        self.force = bool(force)
        self.lock_path = self.outdir.parent / f".{self.outdir.name}.lock"
        self._path: Path | None = None
        self._lock_fd: int | None = None
        self.closed = False

    # ------------------------------------------------------------------ API
    @property
    def path(self) -> Path:
        """The temporary folder of the open run."""
        if self._path is None:
            raise RuntimeError("the run folder is not open")
        return self._path

    def open(self) -> Path:
        """Lock ``outdir``, check it may be replaced, create the temporary folder.

        Returns
        -------
        Path
            The temporary folder to write the run into (also :attr:`path`).

        Raises
        ------
        InputError
            Another run is writing ``outdir`` (its pid is named), ``outdir`` is not a
            folder, or it is a non-empty folder that is not a run folder (without force).
        OutputError
            The folder (or its parent) cannot be created.
        """
        if self._path is not None:
            return self._path
        try:
            self.outdir.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError.from_os_error(exc, self.outdir.parent) from None
        self._lock()
        try:
            self._check_target()
            self._path = self._make_temp()
        except BaseException:
            self._unlock()
            raise
        return self._path

    def close(self) -> Path:
        """Move the run into place (replacing the previous ``outdir``) and unlock.
        Idempotent.

        Returns
        -------
        Path
            ``outdir``.

        Raises
        ------
        OutputError
            The folder could not be moved into place (the run is then left in
            :attr:`path`, the previous run in ``outdir``).
        """
        if self.closed or self._path is None:
            return self.outdir
        with shield():  # a Ctrl-C now must not fall between the two renames
            try:
                self._commit(self._path)
            finally:
                self.closed = True
                self._unlock()
        return self.outdir

    def discard(self) -> None:
        """Remove the temporary folder and unlock; the previous run stays.  Idempotent."""
        if self.closed or self._path is None:
            return
        with shield():
            try:
                shutil.rmtree(self._path, ignore_errors=True)
            finally:
                self.closed = True
                self._unlock()

    def write_bytes(self, name: str, data: bytes) -> Path:
        """Write the run's file ``name`` atomically (an ``OSError`` becomes ``OutputError``).

        Parameters
        ----------
        name
            File name relative to the run folder (``"summary.json"``, ``"report/x.png"``).
        data
            The file's content.

        Returns
        -------
        Path
            The file in the temporary folder (it moves with the folder at close).
        """
        target = self.path / name
        try:
            atomic_write_bytes(target, data)
        except OSError as exc:
            raise OutputError.from_os_error(exc, self.outdir / name) from None
        return target

    def write_text(self, name: str, text: str) -> Path:
        """Write the run's text file ``name`` (UTF-8); see :meth:`write_bytes`.

        Parameters
        ----------
        name
            File name relative to the run folder.
        text
            The file's content.

        Returns
        -------
        Path
        """
        return self.write_bytes(name, text.encode("utf-8"))

    def __enter__(self) -> RunFolder:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if isinstance(exc, InputError):
            self.discard()  # bad input: nothing ran
            return
        self.close()
        if isinstance(exc, OSError):  # a file of the run could not be written
            raise OutputError.from_os_error(exc, self.outdir) from exc

    # ------------------------------------------------------------------ lock
    def _lock(self) -> None:
        for _ in range(100):  # retried only when the lock file was replaced meanwhile
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OutputError.from_os_error(exc, self.lock_path) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _read_pid(fd)
                os.close(fd)
                who = f"process {owner}" if owner else "another process"
                raise _problem(self.requested, f"another uavmission run ({who}) is writing "
                               "this folder; wait for it to finish or stop it") from None
            except OSError as exc:
                os.close(fd)
                raise OutputError.from_os_error(exc, self.lock_path) from None
            # The owner before us removes the lock file when it closes; if it did so after
            # we opened it, our lock is on a file nobody else will see: open the new one.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.lock_path))
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            try:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
            except OSError as exc:
                os.close(fd)
                raise OutputError.from_os_error(exc, self.lock_path) from None
            self._lock_fd = fd
            return
        raise OutputError(self.lock_path, "the lock file keeps being replaced")

    def _unlock(self) -> None:
        fd, self._lock_fd = self._lock_fd, None
        if fd is None:
            return
        # Remove the file while holding the lock (see _lock for the waiting side).
        with contextlib.suppress(OSError):
            os.unlink(self.lock_path)
        os.close(fd)

    # ------------------------------------------------------------------ folders
    def _check_target(self) -> None:
        target = self.outdir
        if not target.exists():
            return
        if not target.is_dir():
            raise _problem(self.requested, "exists and is not a folder")
        cwd = Path.cwd().resolve()
        if cwd == target or target in cwd.parents:
            # The folder is replaced whole: the current folder would vanish under the user.
            raise _problem(self.requested, "is (or contains) the current folder; give "
                           "another folder")
        try:
            empty = next(target.iterdir(), None) is None
        except OSError as exc:
            raise OutputError.from_os_error(exc, target) from None
        if empty or self.force or is_run_folder(target):
            return
        raise _problem(self.requested, "is a folder that is not a uavmission run folder and "
                       "is not empty; give a new or empty folder, or --force to replace it "
                       "(everything in it is removed)")

    def _make_temp(self) -> Path:
        prefix = f".{self.outdir.name}.run-{os.getpid()}-"
        try:
            tmp = Path(tempfile.mkdtemp(prefix=prefix, dir=self.outdir.parent))
            # mkdtemp makes 0700; the run folder gets what a plain mkdir would give it.
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o777 & ~umask)
        except OSError as exc:
            raise OutputError.from_os_error(exc, self.outdir) from None
        return tmp

    def _commit(self, tmp: Path) -> None:
        target = self.outdir
        aside: Path | None = None
        try:
            if target.exists() or target.is_symlink():
                aside = target.parent / f".{target.name}.old-{os.getpid()}-{secrets.token_hex(4)}"
                os.rename(target, aside)
            try:
                os.rename(tmp, target)
            except OSError:
                if aside is not None:  # put the previous run back
                    with contextlib.suppress(OSError):
                        os.rename(aside, target)
                raise
            _fsync_dir(target.parent)
        except OSError as exc:
            raise OutputError.from_os_error(exc, target) from None
        if aside is not None:
            shutil.rmtree(aside, ignore_errors=True)


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _fsync_dir(folder: Path) -> None:
    """Make the renames durable (a no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.EBADF):
            raise
    finally:
        os.close(fd)


def output_error(exc: OSError, path: str | os.PathLike[str] | None = None) -> OutputError:
    """The :class:`~uavmission.errors.OutputError` for an OS error writing a run's file.

    Parameters
    ----------
    exc
        The error.
    path
        The file being written (used when the error names none).

    Returns
    -------
    OutputError
    """
    return OutputError.from_os_error(exc, path)


__all__ = [
    "MCAP_PARTIAL",
    "RUN_FILES",
    "RunFolder",
    "is_run_folder",
    "leftover_runs",
    "output_error",
    "refuse_run_files",
]
