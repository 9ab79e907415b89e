"""parscale run when the machine, not the case, is at fault (issue 24 item 4): a full disk and a
read-only folder give one line naming the path and the cause, exit 1, and no partial set left
(it would keep the disk full)."""
import shutil
from pathlib import Path

import parscale
from machine_faults import free_bytes, full_disk, read_only
from parscale import cli

NATIVE = Path(parscale.__file__).parent / "examples" / "sphere_cooling.toml"


def test_a_full_disk_is_one_line_exit_1_and_leaves_nothing(tmp_path, capsys):
    with full_disk(tmp_path / "disk") as disk:
        before = free_bytes(disk)
        code = cli.main(["run", str(NATIVE), "-q", "--output", str(disk / "out")])
        err = capsys.readouterr().err
        assert code == 1, err
        assert "No space left on device" in err and str(disk) in err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1
        assert sorted(p.name for p in disk.iterdir()) == [".filler"]  # no partial set
        assert free_bytes(disk) >= before


def test_a_read_only_folder_is_one_line_exit_1(tmp_path, capsys):
    with read_only(tmp_path / "ro") as folder:
        code = cli.main(["run", str(NATIVE), "-q", "--output", str(folder / "out")])
        err = capsys.readouterr().err
        assert code == 1, err
        assert "Read-only file system" in err and str(folder) in err
        assert "Traceback" not in err


def test_a_parscale_case_folder_on_a_full_disk_keeps_its_inputs(tmp_path, capsys):
    source = Path(parscale.__file__).parent / "examples" / "parscale_public_sphere"
    with full_disk(tmp_path / "disk", size="4m", leave=64 * 1024) as disk:
        case = disk / "case"
        shutil.copytree(source, case)
        inputs = sorted(p.name for p in case.iterdir())
        code = cli.main(["run", str(case), "-q"])
        err = capsys.readouterr().err
        assert code == 1 and "No space left on device" in err, err
        assert sorted(p.name for p in case.iterdir()) == inputs  # no partial, inputs kept
