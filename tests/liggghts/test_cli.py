"""``python -m liggghts``: bad strains are refused before LIGGGHTS starts (exit 2, a message
naming the field and range); the output folder is claimed (a user's folder is never used, an
earlier output is replaced only with --force, and never while another run writes it). Real
LIGGGHTS, a 4 x 4 bed, 0.5 strain units."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SMALL = "[case]\nlength_ratio = 4\nwidth_ratio = 4\npeclet = 1.0\nbiot = 1e-4\n"


def _cli(*arguments):
    return subprocess.run([sys.executable, "-m", "liggghts", *map(str, arguments)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("arguments, message", [
    (("--settle", "-1", "--average", "0"), "--settle = -1 is outside the allowed range [0, inf)"),
    (("--settle", "1", "--average", "0"), "--average = 0 is outside the allowed range (0, inf)"),
    (("--average", "nan"), "--average = nan is not finite: the allowed range is (0, inf)"),
    (("--sett", "1"), "unrecognized arguments: --sett"),  # no abbreviations
])
def test_bad_strains_are_refused_before_any_run(tmp_path, arguments, message):
    case = tmp_path / "small.toml"
    case.write_text(SMALL)
    done = _cli(case, *arguments)
    assert done.returncode == 2 and message in done.stderr
    assert "g*" not in done.stdout and "Traceback" not in done.stderr
    assert not (tmp_path / "small").exists()


def test_output_folder_is_claimed(tmp_path):
    case = tmp_path / "small.toml"
    case.write_text(SMALL)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "data.csv").write_text("precious")
    refused = _cli(case, "--settle", "0", "--average", "0.5", "--out", mine, "--force")
    assert refused.returncode == 2 and "not made by this project" in refused.stderr
    assert [p.name for p in mine.iterdir()] == ["data.csv"]
    done = _cli(case, "--settle", "0", "--average", "0.5")
    assert done.returncode == 0, done.stderr
    result = json.loads((tmp_path / "small" / "result.json").read_text())
    assert 0.2 < result["conductive_flux"]["mean"] < 1.0  # q_cond/q_s of a short Bi -> 0 run
    again = _cli(case, "--settle", "0", "--average", "0.5")
    assert again.returncode == 2 and "pass --force" in again.stderr
    forced = _cli(case, "--settle", "0", "--average", "0.5", "--force")
    assert forced.returncode == 0 and "g* (free ends)" in forced.stdout
    from folder_lock import held_by_another_process
    kept = (tmp_path / "small" / "result.json").read_bytes()
    with held_by_another_process(tmp_path / "small"):  # --force never empties a running one's
        busy = _cli(case, "--settle", "0", "--average", "0.5", "--force")
    assert busy.returncode == 2 and "is being written by another run now" in busy.stderr
    assert (tmp_path / "small" / "result.json").read_bytes() == kept


def test_ctrl_c_is_one_line_and_exit_code_130(tmp_path):
    import signal
    import time

    case = tmp_path / "small.toml"
    case.write_text(SMALL)
    # as from a terminal: SIGINT raises KeyboardInterrupt (a background job would ignore it)
    code = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler);"
            f" sys.argv = ['liggghts', {str(case)!r}, '--settle', '100', '--average', '100'];"
            " runpy.run_module('liggghts', run_name='__main__')")
    process = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not (tmp_path / "small" / "run" / "in.sheared_bed").exists():  # LIGGGHTS started
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130
    assert err.strip() == "python -m liggghts: interrupted (Ctrl-C); finished results are kept"
    assert not (tmp_path / "small" / "result.json").exists()


@pytest.mark.parametrize("arguments, message", [
    ((), "the following arguments are required"),
    (("fig9", "a.json", "b.json", "1", "1"), "invalid choice: 'fig9'"),
    (("fig5_low_biot", "missing.json", "b.json", "1", "1"),
     "START_JSON missing.json: not a readable sheared-bed result"),
    (("fig5_low_biot", "missing.json", "b.json", "-1", "1"),
     "STRAIN = -1 is outside the allowed range (0, inf)"),
])
def test_rate_study_refuses_bad_input(arguments, message):
    done = subprocess.run([sys.executable, "-m", "liggghts.rate_study", *arguments], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr


def test_an_empty_case_file_and_a_missing_lammps_are_refused_before_any_folder(tmp_path):
    """Issue 24 items 12, 13: an empty case TOML names the missing [case] table; --engine
    lammps without a working $LAMMPS_PYTHON is one line, exit 2, and no half folder."""
    import os

    empty = tmp_path / "empty.toml"
    empty.write_text("")
    done = _cli(empty)
    assert done.returncode == 2 and "[case] table" in done.stderr
    assert not (tmp_path / "empty").exists()
    case = tmp_path / "small.toml"
    case.write_text(SMALL)
    environment = dict(os.environ, LAMMPS_PYTHON=str(tmp_path / "no-python"))
    done = subprocess.run([sys.executable, "-m", "liggghts", str(case), "--engine", "lammps",
                           "--average", "0.2"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env=environment)
    assert done.returncode == 2 and "LAMMPS_PYTHON" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "small").exists()
