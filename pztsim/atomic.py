"""Result folders written atomically: built in a hidden sibling, renamed into place only when complete.

Faults this survives:
  - a failed or interrupted run (an exception, Ctrl-C): the hidden folder is deleted, ``out/name`` stays;
  - a killed run (SIGKILL, a crash, power loss) leaves its hidden folder ``.<name>.tmp.<pid>.<random>``
    behind; the next ``atomic_folder`` into the same ``out`` removes every such folder whose process is
    gone (``remove_stale``), and so the ``.<name>.old.<pid>.<random>`` copy a run killed between its two
    renames leaves.  "Gone" is two tests: no process of that pid here, and no lock on the folder.  A live
    writer holds an flock on its hidden folder, which a run in another PID namespace (a container) or on
    another NFS client sees although it cannot see the pid;
  - a user's own hidden folders in ``out`` are never touched: only the names above, and the older
    naming ``.<name>.<8 chars>`` for the very scenario being written and holding nothing but result files;
  - concurrent runs into the same ``out``: each builds its own hidden folder; the renames into place are
    serialized by an exclusive lock on ``out`` itself (flock), so both succeed and the later one's result
    stays.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import secrets
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

_OURS = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|old)\.(?P<pid>\d+)\.[0-9a-f]{8}$")
# folders of pztsim versions before the pid was in the name: .<name>.<8 random chars> (tempfile.mkdtemp)
_LEGACY = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}$")
LEGACY_AGE_S = 600.0  # a legacy hidden folder this old is a leftover, not a run in progress
RESULT_SUFFIXES = {".csv", ".json", ".png"}  # what a result folder holds (results.ScenarioResult.write)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _unlocked(path: str) -> bool:
    """No process holds the folder's flock (a live writer holds it, wherever its pid lives)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def _only_results(path: str) -> bool:
    """Nothing but the files a result folder holds (no subfolder, no other file)."""
    try:
        return all(e.is_file(follow_symlinks=False) and os.path.splitext(e.name)[1] in RESULT_SUFFIXES
                   for e in os.scandir(path))
    except OSError:
        return False


def remove_stale(out: Path, name: str | None = None) -> list[Path]:
    """Remove the hidden partial folders that killed runs left in ``out`` (of ``name``'s older naming too);
    return what was removed."""
    removed = []
    try:
        entries = list(os.scandir(out))
    except OSError:
        return removed
    now = time.time()
    for e in entries:
        if not e.name.startswith(".") or not e.is_dir(follow_symlinks=False):
            continue
        m = _OURS.match(e.name)
        if m:
            stale = not _alive(int(m.group("pid"))) and _unlocked(e.path)
        else:
            m = _LEGACY.match(e.name)
            try:
                stale = bool(m) and m.group("name") == name and \
                    now - e.stat(follow_symlinks=False).st_mtime > LEGACY_AGE_S and _only_results(e.path)
            except OSError:
                stale = False
        if stale:
            shutil.rmtree(e.path, ignore_errors=True)
            removed.append(Path(e.path))
    return removed


@contextmanager
def locked(folder: Path):
    """An exclusive lock on ``folder`` (flock on the directory itself: no lock file) while the block runs."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _hidden(out: Path, name: str, kind: str) -> Path:
    return out / f".{name}.{kind}.{os.getpid()}.{secrets.token_hex(4)}"


@contextmanager
def atomic_folder(out: Path, name: str):
    """Yield a temporary folder; on success it replaces ``out/name`` (an older copy is removed after the
    rename), on any failure it is deleted and ``out/name`` is left as it was."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with locked(out):  # not while another writer swaps its result in (its .old. copy is in play then)
        remove_stale(out, name)
    final = out / name
    tmp = _hidden(out, name, "tmp")
    tmp.mkdir()
    os.chmod(tmp, 0o755)  # results are for everyone who can read `out`
    held = os.open(tmp, os.O_RDONLY)  # the writer's flock on its folder: alive to every remove_stale
    try:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # a file system without locks: the pid alone tells
        pass
    try:
        yield tmp
        with locked(out):
            old = None
            if final.exists():
                old = _hidden(out, name, "old")
                os.replace(final, old)
            try:
                os.replace(tmp, final)
            except OSError as exc:
                if old is not None and exc.errno in (errno.ENOTEMPTY, errno.EEXIST):
                    os.replace(old, final)  # put the older result back, then report
                    old = None
                raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        os.close(held)


@contextmanager
def atomic_file(path: Path):
    """Yield a staged path beside ``path``; on success it replaces ``path``, on any failure it is deleted
    and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staged = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.part")
    try:
        yield staged
        os.replace(staged, path)
    except BaseException:
        staged.unlink(missing_ok=True)
        raise
