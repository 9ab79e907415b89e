"""An interrupted run continues from its checkpoint and gives the uninterrupted result."""
import numpy as np
import pytest

from parscale.case import Case, simulate
from parscale.cli import CHECKPOINT, main

CASE = {
    "particles": {"count": 3, "radius": [2e-3, 3e-3, 4e-3], "conductivity": 0.5,
                  "density": 1500.0, "heat_capacity": 1200.0},
    "grid": {"nodes": 9},
    "integrator": {"name": "bdf2", "time_step": 0.05},
    "initial_temperature": 700.0,
    "surface": {"heat_transfer_coefficient": [50.0, 100.0, 200.0], "fluid_temperature": 300.0},
    "end_time": 20.0,
    "output_times": [5.0, 10.0, 20.0],
}


class Interrupt(Exception):
    pass


def test_resumed_run_equals_uninterrupted_run(tmp_path):
    case = Case.from_dict(CASE)
    reference = simulate(case)
    checkpoint = tmp_path / "run.npz"

    def stop_halfway(now, end, wall):
        if now >= 12.0:
            raise Interrupt

    with pytest.raises(Interrupt):
        simulate(case, progress=stop_halfway, progress_fraction=0.1, checkpoint=checkpoint,
                 checkpoint_seconds=0.0)
    assert checkpoint.exists()
    resumed = simulate(case, checkpoint=checkpoint)
    np.testing.assert_array_equal(resumed.profiles, reference.profiles)
    np.testing.assert_array_equal(resumed.mean_temperature, reference.mean_temperature)
    np.testing.assert_array_equal(resumed.boundary_heat, reference.boundary_heat)
    np.testing.assert_allclose(resumed.stored_heat_change, reference.stored_heat_change,
                               rtol=1e-13)


def test_checkpoint_of_another_case_is_ignored(tmp_path):
    checkpoint = tmp_path / "run.npz"
    simulate(Case.from_dict(CASE), checkpoint=checkpoint)
    other = dict(CASE, initial_temperature=900.0)
    result = simulate(Case.from_dict(other), checkpoint=checkpoint)
    reference = simulate(Case.from_dict(other))
    np.testing.assert_array_equal(result.profiles, reference.profiles)


def test_cli_removes_the_checkpoint_once_results_are_written(tmp_path):
    import json

    case_file = tmp_path / "case.json"
    case_file.write_text(json.dumps(CASE))
    output = tmp_path / "out"
    assert main(["run", str(case_file), "--output", str(output), "--quiet"]) == 0
    assert (output / "result.json").exists()
    assert not (output / CHECKPOINT).exists()
