"""A LIGGGHTS ERROR after the pre-flight (LIGGGHTS then calls exit()): the CLI names the script
line and command, exits 2 (a bad command) or 1 (LIGGGHTS stopped inside a run), and marks the
output set failed (coupling_status.json; no coupling_summary.json), with the real LIGGGHTS."""
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

from tests.coupling.coupling_helpers import needs_liggghts

pytestmark = needs_liggghts

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "liggghts" / "examples" / "poured_bed_gas_cooling"
COUPLED_RUN = "run           ${coolSteps}"


def _case(folder: Path, before: str = "", after: str = "") -> tuple[Path, str]:
    shutil.copytree(EXAMPLE, folder)
    script = folder / "in.liggghts"
    text = script.read_text()
    marker = "# the coupling, and the per-atom properties ParScale fills"
    assert marker in text and COUPLED_RUN in text
    text = text.replace(marker, before + marker).replace(COUPLED_RUN, COUPLED_RUN + "\n" + after)
    script.write_text(text)
    pascal = folder / "pascal" / "in.pascal"  # output times inside the first coupled run
    pascal.write_text(pascal.read_text().replace("outputTimeStep 0.02", "outputTimeStep 0.001"))
    return folder, text


def _cli(case: Path, *variables) -> subprocess.CompletedProcess:
    arguments = [sys.executable, "-m", "coupling", "run", str(case), "--no-vtk"]
    for name, value in zip(variables[::2], variables[1::2]):
        arguments += ["--var", name, str(value)]
    return subprocess.run(arguments, capture_output=True, text=True, cwd=ROOT, timeout=600)


def _line_of(text: str, start: str) -> int:
    return next(n for n, line in enumerate(text.splitlines(), 1) if line.startswith(start))


def _assert_failed(case: Path, message: str) -> None:
    output = case / "pascal"
    status = json.loads((output / "coupling_status.json").read_text())
    assert status["status"] == "failed" and not status["complete"]
    assert status["message"] == message
    assert not (output / "coupling_summary.json").exists()


def test_bad_command_after_the_first_coupled_run_is_named(tmp_path):
    """The pre-flight runs every run as 'run 0', so a command that only runs after steps were
    made (here: an 'if' on the step number) reaches LIGGGHTS in-process; its ERROR ends the
    worker and the supervisor names the line: exit 2, the set marked failed."""
    case, text = _case(tmp_path / "case", after='variable      cooled equal step\n'
                       'if "${cooled} > ${settleSteps}" then "fix broken all nve/spheer"\n')
    done = _cli(case, "nParticles", 40, "settleSteps", 100, "coolSteps", 300)
    line = _line_of(text, "if ")
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    expected = (f'in.liggghts:{line}: ERROR: Invalid fix style: "nve/spheer" (at: if '
                f'"${{cooled}} > ${{settleSteps}}" then "fix broken all nve/spheer", after 300 '
                f'coupling exchanges)')
    assert f"error: {expected}; the output in {case / 'pascal'} is incomplete" in done.stderr
    _assert_failed(case, expected)
    # the time folders written before the error are there, but the set is marked failed
    assert sorted(p.name for p in (case / "pascal").iterdir() if re.fullmatch(r"[\d.e-]+",
                                                                            p.name)) \
        == ["0", "0.001000", "0.002000", "0.003000"]


def test_an_error_one_of_liggghts_reaches_the_user(tmp_path):
    """error->one prints LIGGGHTS' reason and calls MPI_Abort, which discards a fully buffered
    log.screen: a seed that is not a prime above 10,000, after the coupled run (where the
    pre-flight does not look), was "LIGGGHTS ended the run (exit status 1) without an ERROR
    line". The worker's screen is line-buffered, so the reason and the script line arrive."""
    seed = ("fix           sphere2 all particletemplate/sphere 1001 atom_type 1 density "
            "constant 1000 radius constant ${radius}\n")
    case, text = _case(tmp_path / "case", after=seed)
    done = _cli(case, "nParticles", 20, "settleSteps", 100, "coolSteps", 100)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    expected = (f"in.liggghts:{_line_of(text, 'fix           sphere2')}: ERROR on proc 0: "
                f"Random number generation: It is required that the random seed value is > "
                f"10000 and a prime number. (at: {seed.strip()}, after 100 coupling exchanges)")
    assert f"error: {expected}; the output in" in done.stderr, done.stderr
    assert "MPI_ABORT" not in done.stderr  # Open MPI's notice of the same death: not relayed
    _assert_failed(case, expected)


def test_the_worker_stderr_is_relayed_less_open_mpis_abort_notice():
    """The supervisor copies the worker's stderr line by line, less the block between lines
    of dashes that names MPI_ABORT; any other such block, and an unclosed one, pass."""
    import io

    from coupling.__main__ import relay_stderr

    dashes = b"-" * 74 + b"\n"
    stream = (b"progress: 10 exchanges\n" + dashes + b"MPI_ABORT was invoked on rank 0 in "
              b"communicator MPI_COMM_WORLD\nwith errorcode 1.\n" + dashes + dashes
              + b"a note of another kind\n" + dashes + b"last line\n" + dashes + b"open\n")
    target = io.StringIO()
    relay_stderr(io.BytesIO(stream), target)
    text = target.getvalue()
    assert "MPI_ABORT" not in text and "errorcode" not in text
    assert text == ("progress: 10 exchanges\n" + dashes.decode() + "a note of another kind\n"
                    + dashes.decode() + "last line\n" + dashes.decode() + "open\n")
    # a dashed line that opens no notice holds back at most NOTICE_LINES lines
    long = dashes + b"".join(b"line %d\n" % i for i in range(40))
    target = io.StringIO()

    class Watched(io.BytesIO):  # what the relay had passed on before each read
        seen: list[str] = []

        def readline(self, *args):
            self.seen.append(target.getvalue())
            return super().readline(*args)

    source = Watched(long)
    relay_stderr(source, target)
    assert target.getvalue() == long.decode()
    # held while it might be the notice (the dashes and 19 lines read), then passed on
    # while the stream still runs (20 lines read: more than a notice has)
    assert source.seen[20] == "" and source.seen[21].count("line ") == 20


def test_liggghts_stopping_inside_a_run_is_a_failed_run(tmp_path):
    """Atoms pulled through a removed floor with 'thermo_modify lost error': LIGGGHTS stops
    inside the coupled run: exit 1 (the run failed), the run command named."""
    case, text = _case(tmp_path / "case", before="unfix         floor\n"
                       "fix           pull all gravity 2000. vector 0. 0. -1.\n"
                       "thermo_modify lost error\nthermo        100\n")
    done = _cli(case, "nParticles", 40, "settleSteps", 100, "coolSteps", 3000)
    assert done.returncode == 1, done.stderr
    match = re.search(rf"error: in.liggghts:{_line_of(text, COUPLED_RUN)}: ERROR: Lost atoms: "
                      rf"[^\n]*\(at: run +\$\{{coolSteps\}}\); the output in .* is incomplete",
                      done.stderr)
    assert match, done.stderr
    status = json.loads((case / "pascal" / "coupling_status.json").read_text())
    assert status["status"] == "failed" and "Lost atoms" in status["message"]
    assert not (case / "pascal" / "coupling_summary.json").exists()


def test_what_ended_the_worker(tmp_path):
    """The supervisor's reading of a dead worker (pure logic): LIGGGHTS' last ERROR line
    without its source location, the recorded command; a signal is a failed run whatever the
    command was."""
    from coupling.__main__ import _liggghts_death
    progress = tmp_path / ".coupling_progress.json"
    progress.write_text(json.dumps({"line": 12, "command": "fix a all nve/spheer",
                                    "exchanges": 5}))
    (tmp_path / "log.screen").write_text("ERROR: first (a.cpp:1)\nERROR: Invalid fix style "
                                         "(./src/modify.cpp:850)\n")
    assert _liggghts_death(tmp_path, progress, "in.deck", 1) == (
        "in.deck:12: ERROR: Invalid fix style (at: fix a all nve/spheer, after 5 coupling "
        "exchanges)", False)
    assert _liggghts_death(tmp_path, progress, "in.deck", -9) == (
        "in.deck:12: the run was killed by signal 9 (at: fix a all nve/spheer, after 5 "
        "coupling exchanges)", True)
    progress.write_text(json.dumps({"line": 30, "command": "run 100", "exchanges": 0}))
    assert _liggghts_death(tmp_path, progress, "in.deck", 1)[1] is True


def test_preflight_stops_after_the_run_that_inserts(tmp_path):
    """'run 0' inserts no atoms: after the first run that follows an insertion fix the
    pre-flight stops, so a later 'velocity all set' is not refused (the running deck's
    supervisor names errors there); a script without insertion is checked to its end."""
    from coupling import pascal_case as pc

    script = tmp_path / "in.liggghts"
    heat = ("fix cp all property/global thermalCapacity peratomtype 1000\n"
            "fix heat all heat/gran initial_temperature 300")
    script.write_text(f"atom_style sphere\nfix ins all insert/pack seed 1 region box\n{heat}\n"
                      "fix pc all couple/pascal couple_every 10\nrun 100\n"
                      "velocity all set 0 0 0\nrun 200\n")
    lines = pc.preflight_lines(pc.read_script(script))
    assert lines == ["atom_style sphere", "fix ins all insert/pack seed 1 region box",
                     *heat.split("\n"), "run 0"]
    script.write_text(f"atom_style sphere\n{heat}\nfix pc all couple/pascal couple_every 10\n"
                      "run 100\nvelocity all set 0 0 0\nrun 200\n")
    lines = pc.preflight_lines(pc.read_script(script))
    assert lines == ["atom_style sphere", *heat.split("\n"), "run 0", "velocity all set 0 0 0",
                     "run 0"]
