"""Result sets complete or absent (parscale.output): ParScale time folders in the case folder and
native result folders; reruns with another outputTimeStep leave no stale folders; folders that
parscale did not write are never deleted; refusals before solving (exit 2), Ctrl-C (130)."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import parscale
from parscale import cli, parscale_public
from parscale.case import Case

EXAMPLES = Path(parscale.__file__).parent / "examples"
PARSCALE_EXAMPLE = EXAMPLES / "parscale_public_sphere"
NATIVE_EXAMPLE = EXAMPLES / "sphere_cooling.toml"
REPOSITORY = Path(parscale.__file__).parent.parent


@pytest.fixture
def case_folder(tmp_path):
    target = tmp_path / "case"
    shutil.copytree(PARSCALE_EXAMPLE, target)
    return target


def time_folders(folder):
    return sorted((p.name for p in folder.iterdir()
                   if p.is_dir() and p.name not in ("0", "settings")
                   and not p.name.startswith(".")), key=float)


def set_output_step(folder, step):
    path = folder / "in.file"
    text = path.read_text()
    assert "control outputTimeStep 1\n" in text
    path.write_text(text.replace("control outputTimeStep 1\n", f"control outputTimeStep {step}\n"))


def test_rerun_with_another_output_step_leaves_no_stale_folders(case_folder):
    assert cli.main(["run", str(case_folder), "-q"]) == 0
    assert time_folders(case_folder) == [f"{k}.000000" for k in range(1, 11)]
    set_output_step(case_folder, 2.5)
    assert cli.main(["run", str(case_folder), "-q", "--overwrite"]) == 0
    assert time_folders(case_folder) == ["2.500000", "5.000000", "7.500000", "10.000000"]
    manifest = json.loads((case_folder / ".parscale_output.json").read_text())
    assert sorted(manifest["entries"]) == sorted(time_folders(case_folder) + ["heat.vol_avg"])
    hidden = [p.name for p in case_folder.iterdir() if p.name.startswith(".parscale_")]
    assert hidden == [".parscale_output.json"]  # no staging or old sets left behind
    # the inputs are untouched
    assert (case_folder / "0" / "heat.json").read_bytes() == \
        (PARSCALE_EXAMPLE / "0" / "heat.json").read_bytes()


def test_earlier_result_is_refused_without_overwrite(case_folder, capsys):
    assert cli.main(["run", str(case_folder), "-q"]) == 0
    before = (case_folder / "2.000000" / "heat.json").read_bytes()
    capsys.readouterr()
    assert cli.main(["run", str(case_folder), "-q"]) == 2
    error = capsys.readouterr().err
    assert "earlier parscale run" in error and "--overwrite" in error
    assert (case_folder / "2.000000" / "heat.json").read_bytes() == before


def test_time_folders_parscale_did_not_write_are_never_deleted(case_folder, capsys):
    foreign = case_folder / "3.010000"  # what a ParScale C++ run leaves (drifting name)
    foreign.mkdir()
    (foreign / "heat.json").write_text("{}")
    for extra in ([], ["--overwrite"]):
        assert cli.main(["run", str(case_folder), "-q", *extra]) == 2
        assert "3.010000" in capsys.readouterr().err
    assert (foreign / "heat.json").read_text() == "{}"
    assert time_folders(case_folder) == ["3.010000"]


def test_kill_during_the_solve_leaves_the_old_set(case_folder):
    """A run stopped while writing its time folders (here: at the 5th) leaves the earlier set
    exactly as it was and no new folder beside it."""
    assert cli.main(["run", str(case_folder), "-q"]) == 0
    old = {name: (case_folder / name / "heat.json").read_bytes()
           for name in time_folders(case_folder)}
    set_output_step(case_folder, 2.5)
    loaded = parscale_public.load(case_folder)
    writer = parscale_public.ParScaleWriter(loaded, overwrite=True)
    writer.check()
    writer.begin()
    real_write = writer.write

    def dying_write(index, now, solver):
        if index == 2:
            raise KeyboardInterrupt  # the kill arrives while the 3rd folder is due
        real_write(index, now, solver)

    from parscale.case import simulate
    with pytest.raises(KeyboardInterrupt):
        simulate(loaded.case, step_to_outputs=True, on_output=dying_write, keep_profiles=False)
    assert {name: (case_folder / name / "heat.json").read_bytes()
            for name in time_folders(case_folder)} == old
    writer.result_set.release()  # a killed process's lock goes with it
    # the next run cleans the partial set away and writes its own complete set
    assert cli.main(["run", str(case_folder), "-q", "--overwrite", "--restart"]) == 0
    assert time_folders(case_folder) == ["2.500000", "5.000000", "7.500000", "10.000000"]


def test_kill_in_the_swap_is_finished_by_the_next_run(case_folder):
    """A commit interrupted after the journal was written (some old entries moved aside,
    none of the new moved in) is completed before the next run does anything else."""
    assert cli.main(["run", str(case_folder), "-q"]) == 0
    set_output_step(case_folder, 5)
    loaded = parscale_public.load(case_folder)
    writer = parscale_public.ParScaleWriter(loaded, overwrite=True)
    writer.check()
    writer.begin()
    from parscale import output
    from parscale.case import simulate
    result = simulate(loaded.case, step_to_outputs=True, on_output=writer.write,
                      keep_profiles=False)
    calls = []
    real_replace = os.replace

    def dying_replace(source, target):
        calls.append(source)
        if len(calls) == 4:  # journal written, two old entries moved aside: die
            raise KeyboardInterrupt
        real_replace(source, target)

    output.os.replace = dying_replace
    try:
        with pytest.raises(KeyboardInterrupt):
            writer.finish(result)
    finally:
        output.os.replace = real_replace
    assert (case_folder / ".parscale_partial" / ".parscale_complete").is_file()
    writer.result_set.release()  # a killed process's lock goes with it
    # the next reader (any run of this folder) completes the swap: the new set, nothing else
    parscale_public.ParScaleWriter(loaded, overwrite=True).check()
    assert time_folders(case_folder) == ["5.000000", "10.000000"]
    assert not (case_folder / ".parscale_partial").exists()
    assert not (case_folder / ".parscale_old").exists()


def test_write_json_false_writes_no_time_folders(case_folder):
    (case_folder / "settings" / "parscale.json").write_text(
        json.dumps({"input": {"writeJSON": False, "writeHDF5": False}}))
    assert cli.main(["run", str(case_folder), "-q"]) == 0
    assert time_folders(case_folder) == []
    assert (case_folder / "heat.vol_avg").is_file()


def test_extras_and_debug_containers(case_folder, tmp_path):
    assert cli.main(["run", str(case_folder), "-q", "-o", str(tmp_path / "x"), "--extras"]) == 0
    assert sorted(p.name for p in (tmp_path / "x" / "2.000000").iterdir()) == [
        "heat.json", "heatAv.json", "heatFlux.json", "id.json"]
    assert (tmp_path / "x" / "parscale_case.json").is_file()


def test_integrator_settings_are_reported_as_ignored(case_folder, capsys):
    (case_folder / "settings" / "integrator.json").write_text(json.dumps(
        {"integrator": {"type": "CVODE", "linearSolver": "CVDiag"},
         "parameters": {"absTol": 1e-5, "relTol": 1e-3}}))
    assert cli.main(["run", str(case_folder), "-q"]) == 0
    error = capsys.readouterr().err
    assert "settings/integrator.json" in error and "relTol" in error and "ignored" in error


# ---------------------------------------------------------------------- native result folders
def test_native_rerun_refused_without_overwrite_and_replaced_with_it(tmp_path, capsys):
    output = tmp_path / "native"
    case = Case.load(NATIVE_EXAMPLE).replace(integrator="exponential", time_step=0.5)
    path = tmp_path / "cooling.json"
    path.write_text(json.dumps(case.to_dict()))
    assert cli.main(["run", str(path), "-q", "-o", str(output)]) == 0
    first = (output / "result.json").read_text()
    assert cli.main(["run", str(path), "-q", "-o", str(output)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (output / "result.json").read_text() == first
    assert cli.main(["run", str(path), "-q", "-o", str(output), "--overwrite"]) == 0
    assert sorted(p.name for p in output.iterdir()) == [
        ".parscale_output.json", "profiles.csv", "profiles.npy", "result.json", "series.csv",
        "surface.csv", "surface.npy"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cooling.json", "native"]


def test_native_output_into_a_foreign_folder_or_a_file_is_refused_before_solving(tmp_path,
                                                                                capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    assert cli.main(["run", str(NATIVE_EXAMPLE), "-q", "-o", str(mine), "--overwrite"]) == 2
    assert "not a parscale result folder" in capsys.readouterr().err
    assert (mine / "thesis.tex").read_text() == "keep me"
    file = tmp_path / "file.txt"
    file.write_text("x")
    begin = time.perf_counter()
    assert cli.main(["run", str(PARSCALE_EXAMPLE), "-q", "-o", str(file)]) == 2
    assert "is a file" in capsys.readouterr().err and file.read_text() == "x"
    assert time.perf_counter() - begin < 2.0  # refused before solving


def test_kill_during_a_native_run_leaves_the_old_result(tmp_path):
    output = tmp_path / "native"
    assert cli.main(["run", str(NATIVE_EXAMPLE), "-q", "-o", str(output)]) == 0
    old = {p.name: p.read_bytes() for p in output.iterdir()}
    command = [sys.executable, "-m", "parscale", "run", str(NATIVE_EXAMPLE), "-o", str(output),
               "--overwrite"]
    child = subprocess.Popen(command, cwd=REPOSITORY, stdout=subprocess.PIPE, text=True)
    for line in child.stdout:  # wait until it is solving, then kill it hard
        if line.startswith("progress:  30 %"):
            child.send_signal(signal.SIGKILL)
            break
    child.wait(timeout=60)
    assert child.returncode == -signal.SIGKILL
    assert {p.name: p.read_bytes() for p in output.iterdir()} == old


# ---------------------------------------------------------------------- refusals
def native_case(tmp_path, old, new):
    text = NATIVE_EXAMPLE.read_text()
    assert old in text, old
    path = tmp_path / "case.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("old, new, field", [
    ("conductivity = 1.0", 'conductivity = "1.0"', "particles.conductivity"),
    ("time_step = 0.005", "time_step = 1e-300", "integrator.time_step"),
    ("count = 1", "count = 1_000_000_000_000", "particles.count"),
])
def test_native_refusals_exit_2_name_the_field(tmp_path, capsys, old, new, field):
    path = native_case(tmp_path, old, new)
    begin = time.perf_counter()
    assert cli.main(["run", str(path), "-q", "-o", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"error: {field}"), error  # the field first (pyutils.validation)
    assert "Traceback" not in error and not (tmp_path / "out").exists()
    assert time.perf_counter() - begin < 5.0
    if field == "particles.count":
        assert "GiB" in error  # the estimate


def test_damaged_checkpoint_is_named_with_how_to_discard_it(tmp_path, capsys):
    output = tmp_path / "out"
    staging = tmp_path / ".out.parscale-partial"
    staging.mkdir()
    (staging / ".parscale_staging").touch()
    (staging / ".parscale_checkpoint.npz").write_bytes(b"not a zip file")
    assert cli.main(["run", str(NATIVE_EXAMPLE), "-q", "-o", str(output)]) == 2
    error = capsys.readouterr().err
    assert ".parscale_checkpoint.npz" in error and "--restart" in error
    assert cli.main(["run", str(NATIVE_EXAMPLE), "-q", "-o", str(output), "--restart"]) == 0


def test_ctrl_c_is_one_line_exit_130_and_keeps_the_checkpoint(tmp_path):
    case = Case.load(NATIVE_EXAMPLE).replace(time_step=0.0005)  # 20000 steps: a few seconds
    path = tmp_path / "slow.json"
    path.write_text(json.dumps(case.to_dict()))
    output = tmp_path / "out"
    # SIGINT as at a terminal: a suite started in the background of a non-interactive shell
    # (CI, `./Alltest &`) inherits SIGINT ignored, and the child would rightly ignore it too
    child = subprocess.Popen([sys.executable, "-m", "parscale", "run", str(path), "-o",
                              str(output)], cwd=REPOSITORY, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    for line in child.stdout:
        if line.startswith("progress:  30 %"):  # past the output at 2 s, mid-interval
            child.send_signal(signal.SIGINT)
            break
    _, error = child.communicate(timeout=60)
    assert child.returncode == 130, error
    assert error.count("\n") == 1 and error.startswith("interrupted") and "checkpoint" in error
    checkpoint = tmp_path / ".out.parscale-partial" / ".parscale_checkpoint.npz"
    assert checkpoint.is_file() and not output.exists()
    # the rerun continues from it and completes the set
    completed = subprocess.run([sys.executable, "-m", "parscale", "run", str(path), "-o",
                                str(output)], cwd=REPOSITORY, capture_output=True, text=True)
    assert completed.returncode == 0 and "continuing from checkpoint" in completed.stdout
    assert not checkpoint.parent.exists() and (output / "result.json").is_file()
    # and its streamed files equal an uninterrupted run's
    assert cli.main(["run", str(path), "-q", "-o", str(tmp_path / "whole")]) == 0
    for name in ("profiles.csv", "surface.csv", "series.csv", "profiles.npy", "surface.npy"):
        assert (output / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


def test_recommend_refusals_are_messages(capsys):
    from parscale import recommend
    for arguments in (["--biot", "0"], ["--biot", "2", "--fourier-end", "1e6"],
                      ["--biot", "nan"]):
        assert recommend.main(arguments) == 2
        error = capsys.readouterr().err
        assert error.startswith("error: ") and "error inf" not in error, error
    with pytest.raises(SystemExit) as stop:  # abbreviations are not options
        recommend.main(["--bio", "2"])
    assert stop.value.code == 2
    assert cli.main(["run", str(NATIVE_EXAMPLE), "--overw"]) == 2


def test_volume_average_lines_every_time_step_match_the_per_particle_means(case_folder):
    """heat.vol_avg has ParScale's line per timeStep although the solve stepped output to
    output; two particle groups (radius, T_f) checked against a BDF2 run at timeStep."""
    text = (case_folder / "in.file").read_text().replace("number_particles 1",
                                                         "number_particles 3")
    (case_folder / "in.file").write_text(text.replace("control run 10", "control run 2"))
    heat = {"1": [800.0] * 25 + [300.0], "2": [700.0] * 25 + [350.0],
            "3": [600.0] * 25 + [300.0]}
    (case_folder / "0" / "heat.json").write_text(json.dumps({"name": "heat", "data": heat}))
    (case_folder / "0" / "radius.json").write_text(json.dumps(
        {"name": "radius", "data": {"1": [5e-3], "2": [5e-3], "3": [3e-3]}}))
    assert cli.main(["run", str(case_folder), "-q"]) == 0
    lines = np.loadtxt(case_folder / "heat.vol_avg")
    assert lines.shape == (201, 2) and lines[1, 0] == pytest.approx(0.01)
    reference = parscale_public.load(case_folder, integrator="bdf2")
    from parscale.case import simulate
    series = simulate(reference.case)
    means = np.mean(series.mean_temperature, axis=1)
    np.testing.assert_allclose(lines[:, 0], series.series_time, atol=1e-12)
    np.testing.assert_allclose(lines[:, 1], means, rtol=2e-5)  # %g: 6 digits; BDF2's error


def test_result_files_take_the_umask_mode(tmp_path):
    old = os.umask(0o022)
    try:
        output = tmp_path / "native"
        assert cli.main(["run", str(NATIVE_EXAMPLE), "-q", "-o", str(output)]) == 0
        for path in output.iterdir():
            assert path.stat().st_mode & 0o777 == 0o644, path.name
    finally:
        os.umask(old)


def test_a_second_run_into_the_same_output_is_refused_before_solving(case_folder, tmp_path,
                                                                      capsys):
    """Two runs never share a staging folder: while another run holds the case folder (in
    place) or the result folder, a second run exits 2 with one message and writes nothing;
    a clean run leaves no lock file behind."""
    from folder_lock import held_by_another_process

    with held_by_another_process(case_folder, inside=True) as holder:
        assert cli.main(["run", str(case_folder), "-q"]) == 2
        error = capsys.readouterr().err
        assert "is being written by another run now" in error and f"pid {holder.pid} " in error
        assert time_folders(case_folder) == []
        assert not (case_folder / ".parscale_partial").exists()
    output = tmp_path / "native"
    path = tmp_path / "cooling.json"
    path.write_text(json.dumps(Case.load(NATIVE_EXAMPLE).replace(
        integrator="exponential", time_step=0.5).to_dict()))
    with held_by_another_process(output):
        assert cli.main(["run", str(path), "-q", "-o", str(output)]) == 2
        assert "--output" in capsys.readouterr().err and not output.exists()
    assert cli.main(["run", str(case_folder), "-q"]) == 0  # free again
    assert not any(p.name.endswith("particlebed-lock") for p in case_folder.iterdir())


def test_an_output_folder_that_is_a_symlink_is_its_target(case_folder, tmp_path):
    """Scratch disks are linked in (issue 24 item 3): ``-o LINK --overwrite`` to its own
    earlier result, and ``-o LINK`` to an empty folder, write the set into the link's target
    (the link stays) and never leave the finished solve only in a hidden partial folder."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    link = tmp_path / "link"
    link.symlink_to(scratch, target_is_directory=True)
    assert cli.main(["run", str(case_folder), "-q", "--output", str(link)]) == 0
    first = sorted(p.name for p in scratch.iterdir())
    assert first and link.is_symlink() and link.resolve() == scratch.resolve()
    set_output_step(case_folder, 2.5)
    assert cli.main(["run", str(case_folder), "-q", "--output", str(link), "--overwrite"]) == 0
    assert link.is_symlink() and (scratch / ".parscale_output.json").is_file()
    assert not [p for p in tmp_path.iterdir() if "parscale-partial" in p.name
                or "parscale-old" in p.name]
    assert json.loads((scratch / ".parscale_output.json").read_text())["entries"] != first
