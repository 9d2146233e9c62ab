"""pztsim/atomic.py: what a run removes from --out before it writes, and what it never touches.  The killed run's
own leftovers and the concurrent runs are in tests/test_master_faults.py (processes)."""

import fcntl
import os
import subprocess
import sys
import time

from pztsim.atomic import LEGACY_AGE_S, atomic_folder, remove_stale


def _dead_pid() -> int:
    return int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True, check=True).stdout)


def _aged(path, seconds=LEGACY_AGE_S + 3600):
    old = time.time() - seconds
    os.utime(path, (old, old))


def test_a_users_own_hidden_folders_are_never_removed(tmp_path):
    """The older naming's pattern .<name>.<8 chars> matched any hidden folder: `run --out ~` removed a user's
    .my.projects (thesis included).  Only the scenario being written, holding nothing but result files, is a
    leftover of that naming."""
    mine = {".my.projects": "thesis.tex", ".local.settings": None, ".x_cubic_5mms.abcd1234": "notes.txt",
            ".other.k3j9x_2a": "fat.csv"}
    for name, file in mine.items():
        (tmp_path / name).mkdir()
        if file:
            (tmp_path / name / file).write_text("mine\n")
        _aged(tmp_path / name)
    leftover = tmp_path / ".x_cubic_5mms.k3j9x_2a"
    leftover.mkdir()
    (leftover / "fat.csv").write_text("time\n0\n")
    _aged(leftover)
    with atomic_folder(tmp_path, "x_cubic_5mms") as stage:
        (stage / "summary.json").write_text("{}\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*mine, "x_cubic_5mms"])
    assert (tmp_path / ".my.projects" / "thesis.tex").read_text() == "mine\n"


def test_a_live_writer_the_pid_cannot_see_keeps_its_folder(tmp_path):
    """A run in another PID namespace (a container) or on another NFS client: its pid is not a process here, but
    it holds the flock on its hidden folder, so another run into the same --out leaves it (it removed it, and the
    live run failed writing its figures)."""
    live = tmp_path / f".x_cubic_5mms.tmp.{_dead_pid()}.0123abcd"
    live.mkdir()
    fd = os.open(live, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        assert remove_stale(tmp_path) == [] and live.is_dir()
    finally:
        os.close(fd)
    assert remove_stale(tmp_path) == [live] and not live.exists()  # killed: no process, no lock


def test_the_writer_holds_the_lock_on_its_folder(tmp_path):
    with atomic_folder(tmp_path, "s") as stage:
        fd = os.open(stage, os.O_RDONLY)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                locked = False
            except BlockingIOError:
                locked = True
        finally:
            os.close(fd)
        assert locked
        (stage / "summary.json").write_text("{}\n")
    assert [p.name for p in tmp_path.iterdir()] == ["s"]
