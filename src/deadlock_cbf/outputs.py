"""Output folders that can never delete what the tool did not create.

A run writes into a temporary folder *beside* the target and renames it into place only when complete, so a failed
or interrupted run leaves nothing behind.  Replacing an existing folder (``--overwrite``) is allowed only for a
previous output of this tool — a folder holding the marker file :data:`MARKER` that every output carries, or, for
outputs written before the marker existed, a folder holding nothing but the files the tool writes — and never for
``.``, ``..``, the home folder, the file-system root or any folder that contains the current folder.  The old
folder is moved aside first and deleted only after the new one is in place.

A symbolic link given as the target is followed: the output goes where the link points, the link stays.  The
finished folder gets the permissions of a folder made by ``mkdir`` under the current umask (``mkdtemp`` makes
0700 ones).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import DeadlockCBFError

__all__ = ["MARKER", "TERMINATED", "output_dir", "is_tool_output"]

#: written into every output folder; its presence is what makes a folder replaceable by ``--overwrite``
MARKER = ".deadlock-cbf-output"

#: the files outputs written before the marker existed may contain (suffix or exact name)
_KNOWN_NAMES = {"metrics.json", "trajectory.npz", "scenario.yaml", "summary.json", "summary.md", "evidence.json",
                "evidence.md", "bench.json", "bench.txt", "animation.mp4", "animation.gif"}


def is_tool_output(folder: Path) -> bool:
    """Whether ``folder`` is a previous output of this tool (marker file, or only files the tool writes)."""
    if (folder / MARKER).is_file():
        return True
    entries = list(folder.iterdir())
    return bool(entries) and all(e.is_file() and (e.name in _KNOWN_NAMES or e.suffix == ".png") for e in entries)


def _check_target(target: Path, overwrite: bool, flag: str) -> None:
    cwd = Path.cwd().resolve()
    if target == Path(target.anchor) or target == Path.home().resolve() or target in (cwd, *cwd.parents):
        raise DeadlockCBFError(
            f"{flag} {str(target)!r} is the current folder, one of its parents, the home folder or the root; "
            f"name a new folder, e.g. {flag} {str(target / 'out')!r}")
    if target.exists() and not target.is_dir():
        raise DeadlockCBFError(f"{flag} {str(target)!r} exists and is not a folder; choose another path")
    for parent in target.parents:
        if parent.exists():
            if not parent.is_dir():
                raise DeadlockCBFError(f"{flag} {str(target)!r}: {str(parent)!r} is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise DeadlockCBFError(f"{flag} {str(target)!r}: no permission to write in {str(parent)!r}")
            break
    if target.is_dir() and any(target.iterdir()):
        if not overwrite:
            raise DeadlockCBFError(f"{flag} {str(target)!r} is not empty; choose another folder or pass --overwrite")
        if not is_tool_output(target):
            raise DeadlockCBFError(
                f"{flag} {str(target)!r} holds files this tool did not write, so --overwrite will not replace it; "
                f"choose a new folder (or empty this one yourself)")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: SIGTERM inside :func:`output_dir`: ``terminated`` once received; ``retry`` while KeyboardInterrupt is re-raised
TERMINATED = {"terminated": False, "retry": False}

_RETRY_S = 0.1  # while a SIGTERM is pending, KeyboardInterrupt is raised again this often (s)


def _stop_retries() -> None:
    if TERMINATED["retry"]:  # only the timer this module armed
        TERMINATED["retry"] = False
        signal.setitimer(signal.ITIMER_REAL, 0.0)


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[dict[str, bool]]:
    """SIGTERM raises KeyboardInterrupt inside the block (main thread only), so cleanup runs; the block gets a
    record whose ``terminated`` says whether a SIGTERM arrived inside it.

    A KeyboardInterrupt raised while compiled code has called back into Python can be swallowed ("Exception
    ignored on calling ctypes callback") or surface as another error (a SystemError); so the signal also sets
    ``TERMINATED["terminated"]`` and raises again every :data:`_RETRY_S` seconds (SIGALRM) until cleanup starts.
    """
    def handler(signum: int, frame: object) -> None:
        if TERMINATED["terminated"] and not TERMINATED["retry"]:
            return  # cleaning up already: let it finish
        TERMINATED.update(terminated=True, retry=True)
        block["terminated"] = True
        signal.setitimer(signal.ITIMER_REAL, _RETRY_S, _RETRY_S)
        raise KeyboardInterrupt

    def again(signum: int, frame: object) -> None:
        if TERMINATED["retry"]:
            raise KeyboardInterrupt
    block = {"terminated": False}
    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield block
        return
    TERMINATED.update(terminated=False, retry=False)
    old_alarm = signal.signal(signal.SIGALRM, again)
    try:
        yield block
    finally:
        _stop_retries()
        signal.signal(signal.SIGALRM, old_alarm)
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def output_dir(out: str | Path, overwrite: bool = False, flag: str = "--out") -> Iterator[Path]:
    """A temporary folder beside ``out`` that becomes ``out`` when the block finishes without error.

    Raises:
        DeadlockCBFError: before anything is written, for a target that must not be created or replaced.
    """
    target = Path(os.path.realpath(Path(out).expanduser()))  # follows a symbolic link, resolves '.', '..'
    _check_target(target, overwrite, flag)
    target.parent.mkdir(parents=True, exist_ok=True)
    with _terminate_as_interrupt() as block:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
        try:
            yield tmp
            if block["terminated"]:  # the interrupt was swallowed and the block ran on: never commit it
                raise KeyboardInterrupt
            (tmp / MARKER).write_text("written by deadlock-cbf; --overwrite may replace this folder\n")
            tmp.chmod(0o777 & ~_umask())
            old = None
            if target.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
                os.replace(target, old / "previous")
            os.replace(tmp, target)
        except BaseException:
            _stop_retries()
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
