"""`python -m coupling run` keeps the output rule (issue 24, items 1, 2, 11), with the real
LIGGGHTS: time folders go into the case's pascal/ beside the user's files and never over one
it did not write; -o DIR must be new, empty or the project's; a rerun replaces its own earlier
output only with --force, names it, and leaves no stale time folder; modes follow the umask."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from tests.coupling.coupling_helpers import needs_liggghts

pytestmark = needs_liggghts

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "liggghts" / "examples" / "poured_bed_gas_cooling"
SMALL = ("--var", "nParticles", "40", "--var", "settleSteps", "100", "--var", "coolSteps",
         "300")


def _case(folder: Path, step: float = 0.001) -> Path:
    shutil.copytree(EXAMPLE, folder)
    pascal = folder / "pascal" / "in.pascal"
    text = pascal.read_text()
    assert "outputTimeStep 0.02" in text
    pascal.write_text(text.replace("outputTimeStep 0.02", f"outputTimeStep {step:g}"))
    return folder


def _run(case: Path, *arguments, umask: int | None = None) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "coupling", "run", str(case), "--no-vtk", *SMALL,
               *arguments]
    return subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=600,
                          preexec_fn=(lambda: os.umask(umask)) if umask is not None else None)


def _times(folder: Path) -> list[str]:
    return sorted((entry.name for entry in folder.iterdir() if entry.is_dir()
                   and entry.name.replace(".", "", 1).isdigit() and entry.name != "0"),
                  key=float)


def test_a_users_own_time_folder_is_never_overwritten(tmp_path):
    case = _case(tmp_path / "case")
    mine = case / "pascal" / "0.001"
    mine.mkdir()
    (mine / "heat.json").write_text('{"mine": true}')
    done = _run(case)
    assert done.returncode == 2, done.stderr
    assert "0.001" in done.stderr and "did not write" in done.stderr
    assert "Traceback" not in done.stderr
    assert json.loads((mine / "heat.json").read_text()) == {"mine": True}
    assert not (case / "pascal" / "coupling_summary.json").exists()


def test_output_dir_must_be_new_empty_or_ours(tmp_path):
    case = _case(tmp_path / "case")
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("keep")
    done = _run(case, "-o", str(user))
    assert done.returncode == 2 and "was not made by this project" in done.stderr, done.stderr
    assert sorted(p.name for p in user.iterdir()) == ["notes.txt"]
    afile = tmp_path / "a_file"
    afile.write_text("x")
    done = _run(case, "-o", str(afile))
    assert done.returncode == 2 and "is not a folder" in done.stderr
    assert "Traceback" not in done.stderr and afile.read_text() == "x"
    fresh = tmp_path / "fresh"
    done = _run(case, "-o", str(fresh))
    assert done.returncode == 0, done.stderr
    assert _times(fresh) and (fresh / "coupling_summary.json").is_file()
    again = _run(case, "-o", str(fresh))  # the project's own earlier result: --force only
    assert again.returncode == 2 and "--force" in again.stderr


def test_a_rerun_replaces_only_its_own_output_and_leaves_nothing_stale(tmp_path):
    case = _case(tmp_path / "case")
    pascal = case / "pascal"
    inputs = sorted(p.name for p in pascal.iterdir())
    first = _run(case, umask=0o022)
    assert first.returncode == 0, first.stderr
    before = _times(pascal)
    assert len(before) >= 3
    assert all((pascal / name).stat().st_mode & 0o777 == 0o755 for name in before)
    again = _run(case)
    assert again.returncode == 2 and "earlier run's output" in again.stderr
    # a finer output step, forced: the earlier folders go, the new set stands alone
    (pascal / "in.pascal").write_text((pascal / "in.pascal").read_text().replace(
        "outputTimeStep 0.001", "outputTimeStep 0.0015"))
    forced = _run(case, "--force")
    assert forced.returncode == 0, forced.stderr
    assert "replaced the earlier run's output" in forced.stderr and before[0] in forced.stderr
    summary = json.loads((pascal / "coupling_summary.json").read_text())
    after = _times(pascal)
    assert len(after) == summary["outputs"]  # complete, no stale folder of the first run
    assert all(abs(float(name) / 0.0015 - round(float(name) / 0.0015)) < 1e-6
               for name in after)
    assert json.loads((pascal / "coupling_status.json").read_text())["status"] == "complete"
    # the user's inputs are all still there
    assert set(inputs) <= {p.name for p in pascal.iterdir()}


def test_a_full_disk_fails_the_run_in_one_line_and_marks_it(tmp_path):
    """Issue 24 item 4: the disk fills during the run: one line naming the folder and the
    cause, exit 1, coupling_status.json 'failed' with the message, no partial time folder."""
    from machine_faults import full_disk

    case = _case(tmp_path / "case")
    with full_disk(tmp_path / "disk", size="1m", leave=40 * 1024) as disk:
        out = disk / "out"
        done = _run(case, "-o", str(out))
        assert done.returncode == 1, done.stderr
        assert "No space left on device" in done.stderr and str(out) in done.stderr
        assert "Traceback" not in done.stderr
        status = json.loads((out / "coupling_status.json").read_text())
        assert status["status"] == "failed" and "No space left" in status["message"]
        assert not [p.name for p in out.iterdir() if p.name.startswith(".0")]  # no partial
        assert not (out / "coupling_summary.json").exists()


def test_a_read_only_output_folder_is_one_line(tmp_path):
    from machine_faults import read_only

    case = _case(tmp_path / "case")
    with read_only(tmp_path / "ro") as folder:
        done = _run(case, "-o", str(folder / "out"))
        assert done.returncode == 1, done.stderr
        assert "Read-only file system" in done.stderr and "Traceback" not in done.stderr


def _wait_for(condition, seconds: float = 120.0) -> bool:
    import time
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.1)
    return False


def test_signals_to_the_supervisor_stop_the_whole_run(tmp_path):
    """Issue 24 item 7: SIGTERM (or SIGINT) to ``coupling run`` alone stops its worker tree
    (nothing runs on), keeps the complete time folders, marks the set 'interrupted' (never
    'complete') and exits 143 (130)."""
    import signal
    import time

    import psutil

    for signum, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        case = _case(tmp_path / f"case{code}")
        pascal = case / "pascal"
        command = [sys.executable, "-m", "coupling", "run", str(case), "--no-vtk", "--var",
                   "nParticles", "40", "--var", "settleSteps", "100", "--var", "coolSteps",
                   "400000"]
        # as from a terminal: a test run in the background (``./Alltest &``) inherits SIGINT
        # ignored, which Python then keeps
        supervisor = subprocess.Popen(command, cwd=ROOT, text=True, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, preexec_fn=lambda: signal.signal(
                                          signal.SIGINT, signal.SIG_DFL))
        assert _wait_for(lambda: len(_times(pascal)) >= 2), supervisor.stderr
        tree = psutil.Process(supervisor.pid).children(recursive=True)
        assert tree  # the worker
        supervisor.send_signal(signum)
        _, errors = supervisor.communicate(timeout=60)
        assert supervisor.returncode == code, errors
        assert "Traceback" not in errors
        time.sleep(0.5)
        assert not [process for process in tree if process.is_running()
                    and process.status() != psutil.STATUS_ZOMBIE]
        status = json.loads((pascal / "coupling_status.json").read_text())
        assert status["status"] == "interrupted" and not status["complete"]
        assert not (pascal / "coupling_summary.json").exists()
        for name in _times(pascal):  # what was written is complete
            assert (pascal / name / "heat.json").is_file()


def test_a_run_reports_its_progress(tmp_path):
    """Issue 24 item 10: exchanges done, simulated time, the run's steps (a ${variable}
    evaluated by LIGGGHTS) and the wall time left, at most every progress_every seconds."""
    from coupling.deck import run_case

    case = _case(tmp_path / "case")
    lines = []
    run_case(case, variables={"nParticles": 40, "settleSteps": 100, "coolSteps": 3000},
             vtk=False, progress=lines.append, progress_every=0.0)
    assert len(lines) >= 3000  # one per exchange at progress_every 0
    assert lines[-1].startswith("progress: t = 0.03 s, 3000 exchanges; run 3000/3000 steps")
    middle = lines[len(lines) // 2]
    assert "1500/3000 steps (50 %)" in middle and "s left in this run" in middle
    quiet = []
    run_case(_case(tmp_path / "again"), variables={"nParticles": 40, "settleSteps": 100,
                                                    "coolSteps": 3000},
             vtk=False, progress=quiet.append)  # the CLI's default: every 10 s
    assert len(quiet) <= 2


def test_what_happened_is_said_when_no_exchange_or_no_atom_is_left(tmp_path):
    """Issue 24 item 9: couple_every beyond the run is named as such (not 'no run after the
    coupling fix'); a deck that deletes all its atoms finishes with its ledger and says so."""
    case = _case(tmp_path / "sparse")
    script = case / "in.liggghts"
    text = script.read_text()
    assert "couple_every 1\n" in text
    script.write_text(text.replace("couple_every 1\n", "couple_every 1000000000\n"))
    done = _run(case)
    assert done.returncode == 1, done.stderr
    assert "no coupling exchange happened" in done.stderr and "couple_every = 1000000000" \
        in done.stderr and "no run after" not in done.stderr
    case = _case(tmp_path / "emptied")
    script = case / "in.liggghts"
    text = script.read_text()
    marker = "run           ${coolSteps}\n"
    assert marker in text
    script.write_text(text.replace(marker, marker + "delete_atoms  group all compress no\n"
                                   "run           100\n"))
    done = _run(case)
    assert done.returncode == 0, done.stderr
    assert "every atom left LIGGGHTS" in done.stderr
    summary = json.loads((case / "pascal" / "coupling_summary.json").read_text())
    assert summary["atoms_final"] == 0 and summary["removed"] == 40
    assert abs(summary["ledger"]["relative_residual"]) < 1e-9


def test_more_ranks_than_cores_are_refused_unless_asked(tmp_path):
    """Issue 24 item 6: --ranks 1000 on this machine would oversubscribe it (the load reached
    290 and the run hung): refused in one line, exit 2, before anything starts."""
    case = _case(tmp_path / "case")
    done = _run(case, "--ranks", "1000")
    assert done.returncode == 2 and "--oversubscribe" in done.stderr, done.stderr
    assert not (case / "pascal" / "coupling_status.json").exists()


def test_time_folders_have_parscales_names_and_an_earlier_runs_are_still_known(tmp_path):
    """ParScale names a time folder sprintf("%.6f", t) (parscale.parscale_public.
    time_folder_name); so does coupling run, and it still recognises the %.12g names it wrote
    before (for --force); an outputTimeStep below 1e-6 s, whose names would repeat, is refused
    before anything runs, naming the field."""
    from coupling.deck import _time_name

    assert _time_name("0.020000") == 0.02 and _time_name("0.02") == 0.02
    assert _time_name("0") == 0.0 and _time_name("0.0200") is None
    assert _time_name("1e-3") is None and _time_name("notes") is None
    case = _case(tmp_path / "case", step=5e-7)
    done = _run(case)
    assert done.returncode == 2, done.stderr
    assert "outputTimeStep 5e-07 s" in done.stderr and ">= 1e-6 s" in done.stderr
    assert "Traceback" not in done.stderr and _times(case / "pascal") == []
    # an earlier run's folder under the old name, listed in its manifest: replaced with --force
    case = _case(tmp_path / "earlier", step=0.001)
    old = case / "pascal" / "0.001"
    old.mkdir()
    (case / "pascal" / "coupling_outputs.json").write_text(json.dumps(
        {"made_by": "python -m coupling run (coupling.deck)",
         "entries": ["0.001", "coupling_outputs.json"]}))
    done = _run(case, "--force")
    assert done.returncode == 0, done.stderr
    assert not old.exists() and _times(case / "pascal")[:2] == ["0.001000", "0.002000"]
