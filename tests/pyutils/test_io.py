"""pyutils.io: folder ownership (claim_folder), whole result sets (atomic_folder), file modes."""
import json
import os
import stat

import numpy as np
import pytest

from pyutils import io


def test_claim_refuses_a_users_folder_and_keeps_its_files(tmp_path):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("years of work")
    for force in (False, True):
        with pytest.raises(io.FolderNotOurs, match="thesis.*not made by this project"):
            io.claim_folder(mine, force=force)
    assert (mine / "chapter1.tex").read_text() == "years of work"
    with pytest.raises(io.FolderNotOurs, match="not a folder"):
        io.claim_folder(mine / "chapter1.tex", force=True)


def test_claim_creates_stamps_and_replaces_only_its_own_folder(tmp_path):
    folder = io.claim_folder(tmp_path / "a" / "case")
    assert io.is_ours(folder)
    (folder / "old.txt").write_text("1")
    with pytest.raises(io.FolderNotOurs, match="earlier result.*--force"):
        io.claim_folder(folder)
    assert io.claim_folder(folder, keep=True) == folder and (folder / "old.txt").exists()
    io.claim_folder(folder, force=True)
    assert io.is_ours(folder) and not (folder / "old.txt").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert io.is_ours(io.claim_folder(empty))


def test_atomic_folder_appears_complete_or_not_at_all(tmp_path):
    out = tmp_path / "result"
    with io.atomic_folder(out) as folder:
        (folder / "a.csv").write_text("1\n")
        assert not out.exists()
    assert (out / "a.csv").read_text() == "1\n" and io.is_ours(out)
    with pytest.raises(io.FolderNotOurs, match="--force"):  # refused before the block runs
        with io.atomic_folder(out):
            raise AssertionError("must not run")
    with pytest.raises(RuntimeError):
        with io.atomic_folder(out, force=True) as folder:
            (folder / "b.csv").write_text("partial")
            raise RuntimeError("killed half way")
    assert sorted(p.name for p in out.iterdir()) == [io.STAMP, "a.csv"]  # the old set, whole
    assert [p.name for p in tmp_path.iterdir()] == ["result"]  # no partial folder left
    with io.atomic_folder(out, force=True) as folder:
        (folder / "b.csv").write_text("2\n")
    assert sorted(p.name for p in out.iterdir()) == [io.STAMP, "b.csv"]  # no stale file
    users = tmp_path / "users"
    users.mkdir()
    (users / "x").write_text("keep")
    with pytest.raises(io.FolderNotOurs):
        with io.atomic_folder(users, force=True):
            pass
    assert (users / "x").read_text() == "keep"


def test_result_files_and_folders_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = io.write_json_atomic(tmp_path / "r.json", {"x": 1})
        assert stat.S_IMODE(path.stat().st_mode) == 0o644
        with io.atomic_folder(tmp_path / "set") as folder:
            pass
        assert stat.S_IMODE((tmp_path / "set").stat().st_mode) == 0o755
        os.umask(0o007)
        path = io.write_text_atomic(tmp_path / "g.txt", "x")
        assert stat.S_IMODE(path.stat().st_mode) == 0o660
    finally:
        os.umask(old)


def test_json_without_nan_literals(tmp_path):
    with pytest.raises(ValueError):
        io.write_json_atomic(tmp_path / "s.json", {"x": float("nan")}, allow_nan=False)
    assert not (tmp_path / "s.json").exists()
    data = {"x": [1.0, float("inf")], "y": np.array([np.nan, 2.0]), "z": np.float64("nan")}
    io.write_json_atomic(tmp_path / "s.json", io.finite_or_none(data), allow_nan=False)
    assert json.loads((tmp_path / "s.json").read_text()) == {"x": [1.0, None], "y": [None, 2.0],
                                                             "z": None}


def test_a_folder_held_by_another_run_is_refused_and_freed_when_that_run_dies(tmp_path):
    """One run at a time per folder: the second is refused with the holder's pid; a holder
    killed with SIGKILL leaves no stale lock."""
    import signal

    from folder_lock import held_by_another_process

    out = tmp_path / "sweep"
    with held_by_another_process(out) as holder:
        with pytest.raises(io.FolderBusy, match=rf"{out} is being written by another run now "
                                                rf"\(pid {holder.pid} "):
            io.hold_folder(out)
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
        with io.exclusive(out):  # the dead run's lock went with it
            with pytest.raises(io.FolderBusy):  # and this one is held now, in this process
                io.hold_folder(out)
    assert isinstance(io.FolderBusy("x"), ValueError)  # a refusal: exit code 2
    assert io.lock_file(out) == tmp_path / ".sweep.particlebed-lock"
    assert io.lock_file(out, inside=True) == out / ".particlebed-lock"
    assert not io.lock_file(out).exists()  # a released lock leaves no file behind


def test_a_symlinked_folder_is_claimed_and_replaced_as_its_target(tmp_path):
    """--force on a link to a project folder empties the target (the link stays); a link to
    a user's folder is refused like the folder itself (issue 24 item 3)."""
    from pyutils.io import FolderNotOurs, atomic_folder, claim_folder

    target = claim_folder(tmp_path / "made")
    (target / "old.txt").write_text("old")
    link = tmp_path / "link"
    link.symlink_to(target, target_is_directory=True)
    claimed = claim_folder(link, force=True)
    assert link.is_symlink() and claimed == target.resolve()
    assert not (target / "old.txt").exists()
    with atomic_folder(link, force=True) as folder:
        (folder / "new.txt").write_text("new")
    assert link.is_symlink() and (link / "new.txt").read_text() == "new"
    user = tmp_path / "user"
    user.mkdir()
    (user / "mine.txt").write_text("mine")
    (tmp_path / "userlink").symlink_to(user, target_is_directory=True)
    with pytest.raises(FolderNotOurs, match="not made by this project"):
        claim_folder(tmp_path / "userlink", force=True)
    assert (user / "mine.txt").read_text() == "mine"
