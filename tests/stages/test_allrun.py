"""The ./Allrun driver: no abbreviated options, each stage's data record their mode, and the
summary never claims a mode the data were not made in."""
import json

import pytest

from stages import allrun
from pyutils.io import STAMP


def test_abbreviations_are_refused(capsys):
    assert allrun.main(["--li"]) == 2  # was: --list (and --f, --fu, --ful: the full mode)
    assert "unrecognized arguments: --li" in capsys.readouterr().err
    assert allrun.main(["--list"]) == 0
    for abbreviation in ("--f", "--fu", "--ful"):  # (before the fix: hours of full mode)
        assert allrun.main([abbreviation]) == 2


def _section(folder, mode, recorded=None, complete=True):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "section.md").write_text(f"## x\n\n_{mode} mode, 12.0 s wall time_\n\nbody\n")
    if recorded is not None:
        (folder / allrun.MODE_FILE).write_text(json.dumps({"mode": recorded,
                                                           "complete": complete}))


@pytest.mark.parametrize("recorded, complete, expected", [
    ("quick", True, "_quick mode, 12.0 s wall time_"),
    ("full", False, "**Mode mismatch:** this section was written in quick mode, but a full-mode "
                    "run started on"),
    ("full", True, "**Mode mismatch:**"),
    ("quick", False, "**Incomplete:** a quick-mode run of this stage did not finish"),
    (None, True, "**Mode not recorded:**"),
])
def test_summary_checks_the_recorded_mode(tmp_path, recorded, complete, expected):
    _section(tmp_path / "parscale", "quick", recorded, complete)
    allrun._write_summary(tmp_path)
    summary = (tmp_path / "summary.md").read_text()
    assert expected in summary and "body" in summary
    if recorded != "quick" or not complete:
        assert "_quick mode" not in summary  # the claim itself is gone


def test_results_folder_of_a_user_is_refused(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "paper.tex").write_text("x")
    assert allrun.main(["--results", str(mine), "parscale"]) == 2
    assert "not made by this project" in capsys.readouterr().err
    assert [p.name for p in mine.iterdir()] == ["paper.tex"]
    old = tmp_path / "old"  # a results folder from before the stamps: adopted
    old.mkdir()
    (old / "summary.md").write_text("# Results\n")
    assert allrun._claim(old, "summary.md") == old and (old / STAMP).is_file()


def test_driver_records_the_mode_of_each_run(tmp_path, monkeypatch):
    """A stage module standing in for a real one (the driver's bookkeeping is pure logic)."""
    (tmp_path / "tiny_stage.py").write_text(
        "def run(context):\n"
        "    if context.full:\n"
        "        (context.directory / 'data.txt').write_text('half of the full run')\n"
        "        raise RuntimeError('killed')\n"
        "    (context.directory / 'data.txt').write_text('quick')\n"
        "    return 'quick data'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(allrun, "STAGES", {"tiny": "tiny_stage"})
    results = tmp_path / "results"
    assert allrun.main(["--in-process", "--results", str(results), "tiny"]) == 0
    assert json.loads((results / "tiny" / allrun.MODE_FILE).read_text()) == \
        {"mode": "quick", "complete": True}
    assert "_quick mode, " in (results / "summary.md").read_text()
    assert allrun.main(["--in-process", "--results", str(results), "--full", "tiny"]) == 1
    summary = (results / "summary.md").read_text()
    assert "**Incomplete:** a full-mode run of this stage did not finish" in summary
    assert "_full mode, " not in summary and "_quick mode, " not in summary


def test_a_stage_another_allrun_is_running_is_refused_before_anything_starts(tmp_path, capsys):
    """Two ./Allrun of one stage never mix: the second is refused (exit 2, one message) and
    writes nothing into the stage's folder (the running one's section and data stay)."""
    from folder_lock import held_by_another_process

    results = tmp_path / "results"
    stage = results / "parscale"
    allrun._claim(results, "summary.md")
    allrun._claim(stage, "section.md")
    (stage / "section.md").write_text("## parscale\n\nthe running one's\n")
    with held_by_another_process(stage) as holder:
        assert allrun.main(["--results", str(results), "sphere_cht", "parscale"]) == 2
    error = capsys.readouterr().err
    assert "is being written by another run now" in error and f"pid {holder.pid} " in error
    assert (stage / "section.md").read_text() == "## parscale\n\nthe running one's\n"
    assert not (results / "summary.md").exists()
