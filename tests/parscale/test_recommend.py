"""parscale.recommend: the cheapest model that meets a requested error, with an honest estimate."""
import json
import subprocess
import sys

import numpy as np
import pytest

from parscale import InputError, cooling_curve
from parscale.recommend import recommend
from pyutils.analytical import sphere_cooling_mean_theta


def test_small_biot_gets_the_lumped_model():
    result = recommend(1e-3, tolerance=1e-3)
    assert result.model == "lumped" and result.nodes == 1
    assert result.estimated_error == pytest.approx(3.3e-4, rel=0.1)


def test_high_biot_gets_the_fewest_nodes_that_meet_the_tolerance():
    result = recommend(2.0, tolerance=1e-3)
    assert (result.model, result.scheme, result.nodes) == ("1-D", "compact4", 8)
    assert result.estimated_error <= 1e-3
    assert result.lumped_error > 0.5  # the lumped model would be badly wrong here
    # one node fewer misses the tolerance: the choice is the cheapest
    assert recommend(2.0, tolerance=result.estimated_error * 0.999).nodes > 8


def test_estimated_error_is_what_an_independent_run_shows():
    result = recommend(0.5, tolerance=1e-3)
    fourier = np.geomspace(0.01, 5.0, 25)
    exact = sphere_cooling_mean_theta(fourier, 0.5)
    if result.model == "lumped":
        pytest.fail("Bi = 0.5 needs the 1-D model at 1e-3")
    mean = cooling_curve(0.5, fourier, nodes=result.nodes)
    keep = exact >= 0.01
    assert np.max(np.abs(mean - exact)[keep] / exact[keep]) <= result.estimated_error * 1.01


def test_bad_input_names_the_field():
    with pytest.raises(InputError, match="biot"):
        recommend(-1.0)
    with pytest.raises(InputError, match="tolerance"):
        recommend(1.0, tolerance=2.0)


def test_cli_prints_json():
    completed = subprocess.run([sys.executable, "-m", "parscale", "recommend", "--biot", "1e-3",
                                "--tolerance", "1e-3", "--json"], capture_output=True, text=True,
                               check=True)
    assert json.loads(completed.stdout)["model"] == "lumped"
