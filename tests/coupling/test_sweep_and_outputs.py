"""Sweep runner (grid file, resume, parallel workers), VTK/picture output, bed recommend."""
import json

import meshio
import numpy as np
import pytest

from coupling_helpers import SMALL, needs_liggghts
from coupling.bed import CoupledBed
from coupling.output import save_snapshot, write_particles_vtk
from coupling.recommend import measured_lumped_error, recommend_bed
from stages.render import render_in_child
from coupling.sweep import load_grid, run_sweep
from liggghts.case import ShearedBedCase

GRID = """
[sweep]
name = "tiny"
settle_strain = 0.0
average_strain = 0.5
samples_per_strain = 10.0
initial_profile = "auto"
engine = "walls"

[sweep.base]
length_ratio = 4
width_ratio = 4
peclet = 1.0

[sweep.grid]
biot = [1e-4, 2.0]
"""


def test_grid_file_expands_and_rejects_bad_fields(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(GRID)
    name, points = load_grid(path)
    assert name == "tiny" and [p.case.biot for p in points] == [1e-4, 2.0]
    assert [p.case.initial_profile for p in points] == ["linear", "fin"]
    assert len({p.key for p in points}) == 2
    path.write_text(GRID.replace("biot = [1e-4, 2.0]", "biot = [1e-4, 30.0]"))
    with pytest.raises(ValueError, match=r"biot = 30 is outside the allowed range \[0, 25\]"):
        load_grid(path)
    path.write_text(GRID.replace("settle_strain = 0.0", "settle_strain = -1.0"))
    with pytest.raises(ValueError, match=r"sweep.settle_strain = -1 is outside the allowed "
                                         r"range \[0, inf\)"):
        load_grid(path)
    path.write_text(GRID.replace('name = "tiny"', 'name = "tiny"\nspeed = 2'))
    with pytest.raises(ValueError, match="unknown sweep field"):
        load_grid(path)


def test_a_scene_interval_is_each_point_s_own_on_one_trajectory_per_mechanics(tmp_path):
    """coupling_interval = "scene": a trajectory is read every n DEM steps, n the smallest of
    its states' coupling.recommend.coupling_interval (at gamma_dot 1e-4: Pe 1 at Bi 25 asks
    6 steps, Pe 100 400; Pe 0.01 at Bi 25 asks 1, at Bi 1e-4 12), and each point steps at the
    largest multiple of n up to its own that keeps the sampling plan (40,000 DEM steps a
    sample at n = 1: 12 becomes 10; 40,002 at n = 6: 400 becomes 354); the states of one
    mechanics stay one trajectory; each point's key is the key of the point with that integer;
    it is the Lees-Edwards default; the rough-wall bed, where it was not measured, refuses
    it."""
    path = tmp_path / "grid.toml"
    text = (GRID.replace('engine = "walls"', 'engine = "lees_edwards"')
            .replace("peclet = 1.0", "shear_rate_dimensionless = 1e-4")
            .replace("biot = [1e-4, 2.0]", "biot = [1e-4, 25.0]\npeclet = [PECLETS]")
            .replace("[sweep.base]", "[sweep.options]\ncoupling_interval = \"scene\"\n\n"
                                     "[sweep.base]"))
    for peclets, expected in (("1.0, 100.0", [354, 354, 6, 354]), ("100.0", [400, 400]),
                              ("0.01, 100.0", [10, 400, 1, 400])):
        path.write_text(text.replace("PECLETS", peclets))
        _, points = load_grid(path)
        assert [p.options.coupling_interval for p in points] == expected
        assert len({p.mechanics_key for p in points}) == 1
        for point in points:
            own = point.options.coupling_interval
            fixed = path.read_text().replace('coupling_interval = "scene"',
                                             f"coupling_interval = {own}")
            same = [other for other in load_grid(_write(tmp_path / "fixed.toml", fixed))[1]
                    if other.case == point.case]
            assert [other.key for other in same] == [point.key]
    # the default of a Lees-Edwards grid is the scene's; the rough-wall bed's is 1
    path.write_text(text.replace("PECLETS", "0.01, 100.0")
                    .replace('[sweep.options]\ncoupling_interval = "scene"\n', ""))
    assert [p.options.coupling_interval for p in load_grid(path)[1]] == [10, 400, 1, 400]
    path.write_text(GRID)
    assert {p.options.coupling_interval for p in load_grid(path)[1]} == {1}
    path.write_text(GRID.replace("[sweep.base]", "[sweep.options]\ncoupling_interval = "
                                                 "\"scene\"\n\n[sweep.base]"))
    with pytest.raises(ValueError, match="measured on the Lees-Edwards bed only"):
        load_grid(path)


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.liggghts
@needs_liggghts
def test_sweep_runs_in_parallel_and_resumes_without_redoing_points(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(GRID)
    _, points = load_grid(path)
    messages = []
    results = run_sweep(points, tmp_path / "out", workers=2, progress=messages.append)
    assert len(results) == 2 and "2 to run, 2 worker(s)" in messages[0]
    assert any("about" in m and "s left" in m for m in messages[1:])
    stored = json.loads((tmp_path / "out" / "points" / f"{points[1].key}.json").read_text())
    assert stored["parameters"]["case"]["biot"] == 2.0  # results carry their parameters
    assert abs(stored["result"]["energy_ledger"]["relative_residual"]) < 1e-9
    stamps = {p.key: (tmp_path / "out" / "points" / f"{p.key}.json").stat().st_mtime_ns
              for p in points}
    messages.clear()
    again = run_sweep(points, tmp_path / "out", progress=messages.append)
    assert "2 already done, 0 to run" in messages[0]
    assert again[points[0].key]["conductive_flux"] == results[points[0].key]["conductive_flux"]
    assert all((tmp_path / "out" / "points" / f"{k}.json").stat().st_mtime_ns == v
               for k, v in stamps.items())
    assert not list((tmp_path / "out" / "points").glob(".*.tmp"))  # atomic: no leftovers


@pytest.mark.liggghts
@needs_liggghts
def test_vtk_particles_and_fig8_picture(tmp_path):
    case = ShearedBedCase(peclet=100.0, biot=25.0, initial_profile="uniform", **SMALL)
    with CoupledBed(case, tmp_path / "bed") as bed:
        bed.advance(400)
        snap = bed.snapshot()
    vtk = write_particles_vtk(snap, tmp_path / "particles.vtu")
    mesh = meshio.read(vtk)
    assert mesh.points.shape == (len(snap.ids), 3)
    for name in ("surface_temperature", "centre_temperature", "mean_temperature", "radius"):
        assert np.array_equal(mesh.point_data[name], getattr(snap, name) if name != "radius"
                              else snap.radii)
    # Pe = 100, Bi = 25: particles that left A keep a hot core under a cooled surface
    assert np.max(snap.centre_temperature - snap.surface_temperature) > 5.0
    npz = save_snapshot(snap, tmp_path / "snap.npz",
                        box_lengths=[case.box_length, case.box_height, case.box_width])
    image = render_in_child(npz, tmp_path / "fig8.png", title="Pe = 100, Bi = 25",
                            temperature_range=(300.0, 400.0))
    assert image.stat().st_size > 20_000 and image.read_bytes()[:4] == b"\x89PNG"


def test_bed_recommend_follows_the_measured_differences():
    rows = [{"peclet": 0.01, "biot": 1e-3, "power_top_difference": 1e-4,
             "conductive_difference": 1e-4},
            {"peclet": 0.01, "biot": 25.0, "power_top_difference": 1e-5,
             "conductive_difference": 2e-5},
            {"peclet": 100.0, "biot": 1e-3, "power_top_difference": -0.04,
             "conductive_difference": 0.002},
            {"peclet": 100.0, "biot": 25.0, "power_top_difference": 0.6,
             "conductive_difference": 0.37}]
    # fast-conducting particles (Pe = 0.01) stay lumped even at Bi = 25 in the bed, although a
    # single particle at Bi = 25 needs the radial model
    choice = recommend_bed(0.01, 25.0, measurements=rows)
    assert choice.model == "lumped" and choice.basis == "measured"
    assert choice.single_particle_lumped_error > 0.005
    high = recommend_bed(100.0, 25.0, measurements=rows)
    assert high.model == "1-D" and high.nodes >= 5 and high.estimated_flux_error == 0.6
    # log-log interpolation between the corners
    middle = measured_lumped_error(1.0, 25.0 ** 0.5 * 1e-3 ** 0.5, rows)
    assert middle == pytest.approx(0.25 * (1e-4 + 2e-5 + 0.04 + 0.6), rel=1e-9)
    assert np.isnan(measured_lumped_error(1e3, 1.0, rows))
    assert recommend_bed(1.0, 1e-4, measurements=rows).basis.startswith("paper bound")
    with pytest.raises(ValueError, match="biot = -1"):
        recommend_bed(1.0, -1.0)
    with pytest.raises(ValueError, match="tolerance"):
        recommend_bed(1.0, 1.0, tolerance=2.0)


def test_every_shipped_point_is_a_point_of_its_grid():
    """The shipped grids name coupling_interval = 1 (the Lees-Edwards default is the
    scene's): every stored point of coupling/reference_runs keeps its key in its grid."""
    from coupling.sweep import GRIDS
    references = GRIDS.parent / "reference_runs"
    checked = 0
    for grid in sorted(GRIDS.glob("*.toml")):
        name, points = load_grid(grid)
        stored = {path.stem for path in (references / name / "points").glob("*.json")}
        assert stored <= {point.key for point in points}, name
        checked += len(stored)
    assert checked >= 273
