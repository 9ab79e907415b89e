"""``python -m liggghts``: bad strains are refused before LIGGGHTS starts (exit 2, a message
naming the field and range); the output folder is claimed (a user's folder is never used, an
earlier output is replaced only with --force). Real LIGGGHTS, a 4 x 4 bed, 0.5 strain units."""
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
    (("--average", "nan"), "--average = nan is outside"),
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
