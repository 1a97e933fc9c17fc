"""``benchmarks.gpu_lock.turn``: compiles share the lock, device runs hold it alone."""

from __future__ import annotations

import fcntl

from benchmarks import gpu_lock


def _can_lock(path, mode) -> bool:
    with open(path, "a") as f:  # a second open file description: flock conflicts with it
        try:
            fcntl.flock(f, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        fcntl.flock(f, fcntl.LOCK_UN)
        return True


def test_compiles_share_the_lock_and_runs_exclude_everyone(tmp_path, monkeypatch):
    path = tmp_path / "gpu.lock"
    monkeypatch.setattr(gpu_lock, "PATH", str(path))
    with gpu_lock.turn(shared=True):  # a compile: other compiles go on, no timed run
        assert _can_lock(path, fcntl.LOCK_SH)
        assert not _can_lock(path, fcntl.LOCK_EX)
    with gpu_lock.turn():  # a timed run: neither compiles nor runs of others
        assert not _can_lock(path, fcntl.LOCK_SH)
        assert not _can_lock(path, fcntl.LOCK_EX)
    assert _can_lock(path, fcntl.LOCK_EX)  # released


def test_without_a_lock_file_nothing_is_locked_or_created(tmp_path, monkeypatch):
    monkeypatch.setattr(gpu_lock, "PATH", None)
    with gpu_lock.turn(), gpu_lock.turn(shared=True):
        pass  # the exclusive turn does not block the nested one: no lock taken
    assert list(tmp_path.iterdir()) == []
