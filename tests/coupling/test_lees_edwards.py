"""The coupled bed on Lees-Edwards shear: the real LAMMPS in a child process + parscale here.

Needs the LAMMPS interpreter (``$LAMMPS_PYTHON``, .venv-lammps from tools/setup.sh).
"""
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from coupling.bed import CouplingOptions
from coupling.fluid_exchange import GunnExchange
from coupling.lees_edwards import LammpsChildError, LeesEdwardsCoupledBed, measure_lees_edwards
from liggghts.case import ShearedBedCase
from liggghts.lammps_bed import lammps_available, run_lees_edwards

needs_lammps = pytest.mark.skipif(not lammps_available(),
                                  reason="no LAMMPS interpreter (set LAMMPS_PYTHON)")

#: 4 x 15 x 4 d_p, 293 spheres, 400 DEM steps per strain unit
SMALL = dict(length_ratio=4, width_ratio=4, shear_rate_dimensionless=1e-1)
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def coupled(tmp_path_factory):
    """600 DEM steps (1.5 strain units) at Pe = 1, Bi = 2, 10 nodes, coupled every step."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
    bed = LeesEdwardsCoupledBed(case, tmp_path_factory.mktemp("lees_edwards")).start()
    bed.advance(600)
    yield case, bed
    bed.close()


@needs_lammps
def test_energy_is_conserved_with_the_real_lammps(coupled):
    """Stored heat of all particles = heat from A + heat from C + heat from the fluid."""
    case, bed = coupled
    ledger = bed.energy_ledger()
    scale = abs(ledger["from_top"]) + abs(ledger["from_bottom"]) + abs(ledger["from_fluid"])
    assert scale > 100.0  # J: the balance is not trivially zero
    assert abs(ledger["residual"]) < 1e-10 * scale  # measured ~1e-12
    assert abs(ledger["contact_sum"]) < 1e-10 * scale  # LAMMPS' conduction only moves heat
    assert ledger["from_top"] > 0 > ledger["from_bottom"]  # hot A feeds, cold C drains
    assert ledger["from_fluid"] != 0.0
    assert bed.step_count == 600 and bed.coupling_count == 600
    assert set(bed.timings) == {"dem", "coupling", "contacts", "ipc"}
    assert min(bed.timings[key] for key in ("dem", "coupling", "contacts")) > 0
    assert bed.timings["ipc"] >= 0  # (pipelined: the exchange runs beside the child's steps)
    assert not bed.side.conducts  # the default: the contact list, pipelined


@needs_lammps
def test_regions_are_held_and_profiles_are_radial(coupled):
    """A and C are held, and at Bi = 2 surface and mean temperatures differ in region B."""
    case, bed = coupled
    snap = bed.snapshot()
    assert np.array_equal(snap.ids, np.arange(1, 294))
    region = bed.region_rows
    held = np.where(region > 0, case.temperature_top, case.temperature_bottom)[region != 0]
    assert np.allclose(snap.mean_temperature[region != 0], held, rtol=1e-13, atol=0)
    assert np.array_equal(snap.surface_temperature[region != 0], held)
    low, high = case.region_b_bounds
    y = snap.positions[:, 1]
    inside = (y > low + 1) & (y < high - 1)
    assert inside.sum() > 150
    difference = np.abs(snap.surface_temperature - snap.mean_temperature)[inside]
    assert 0.05 < np.max(difference) < 5.0
    assert np.all((snap.positions[:, 0] >= 0) & (snap.positions[:, 0] < case.box_length))
    assert snap.profiles.shape == (10, 293)


@needs_lammps
def test_the_contact_list_is_lammps_own(tmp_path):
    """The contacts the loop conducts through (coupling.dem.contacts, found in this process
    from the positions and the tilted box) are the pairs LAMMPS' own pair style sees: the
    same pairs, each once, and the same centre distances, through the periodic and sheared
    images and the box's flips (LAMMPS' ``compute property/local patom1 patom2 cutoff
    radius`` and ``compute pair/local dist``, dumped at the same steps). 1,000 steps at
    gamma_dot = 0.1: 2.5 strain units, the tilt flips five times."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, **SMALL)
    seen = {}

    class Recording(LeesEdwardsCoupledBed):
        def exchange(self, reading):
            if reading.step % 100 == 0:
                seen[reading.step] = {(int(min(a, b)), int(max(a, b))): float(d) for a, b, d in
                                      zip(reading.first, reading.second, reading.distance)}
            super().exchange(reading)

    dump = tmp_path / "pairs.txt"
    with Recording(case, tmp_path, lammps_conducts=False) as bed:  # the list, not LAMMPS
        bed.command("compute pairs all property/local patom1 patom2 cutoff radius")
        bed.command("compute distance all pair/local dist cutoff radius")
        bed.command(f"dump pairs all local 100 {dump} c_pairs[1] c_pairs[2] c_distance")
        bed.command("dump_modify pairs format float %.17g")
        bed.advance(1000)
        bed.command("undump pairs")
    dumped, step, section = {}, None, None
    for line in dump.read_text().splitlines():
        if line.startswith("ITEM:"):
            section = line.split()[1]
        elif section == "TIMESTEP":
            step = int(line)
            dumped[step] = {}
        elif section == "ENTRIES":
            first, second, distance = line.split()
            a, b = int(float(first)) - 1, int(float(second)) - 1
            dumped[step][(min(a, b), max(a, b))] = float(distance)
    assert sorted(seen) == [step for step in sorted(dumped) if step > 0]
    for step, pairs in seen.items():
        assert set(pairs) == set(dumped[step]), step
        assert max(abs(pairs[key] - dumped[step][key]) for key in pairs) < 1e-12
        assert len(pairs) > 200  # ~2.7 contacts a sphere
    assert bed.side.contacts.rebuilds < 1000 // 5  # a Verlet list, not a search per step


@needs_lammps
def test_homogeneous_shear_and_small_biot_agree_with_the_lumped_lammps_bed(tmp_path):
    """Lees-Edwards: the mean velocity profile is linear with slope gamma; at Bi = 1e-4 the
    coupled bed (1-D particles) gives the mean temperature profile and conductive flux of
    lammps_bed's lumped LAMMPS run within their statistical errors. 5 x 15 x 5 d_p (the 4 x 4
    box forms a shear band, tests/liggghts/test_lammps.py), Pe = 0.01, coupled every step
    (each particle's thermal time is ~4 DEM steps here)."""
    case = ShearedBedCase(length_ratio=5, width_ratio=5, peclet=0.01, biot=1e-4)
    coupled = measure_lees_edwards(case, tmp_path / "coupled", settle_strain=2.0,
                                   average_strain=8.0)
    lumped = run_lees_edwards(case, tmp_path / "lumped", settle_strain=2.0, average_strain=8.0)
    velocity = coupled["velocity"]
    assert 0.9 < velocity["slope_over_shear_rate"] < 1.1  # measured 0.946
    assert velocity["rms_deviation_over_wall_speed"] < 0.04  # measured 0.008
    assert abs(coupled["energy_ledger"]["relative_residual"]) < 1e-10
    theta = np.array(coupled["profile"]["mean_temperature"]) - case.fluid_temperature
    reference = np.array(lumped["profile"]["theta"])
    sigma = np.array(lumped["profile"]["standard_error"])
    assert np.max(np.abs(theta - reference)) < 1.5  # K, of 100 K; measured 0.88 K
    assert np.sqrt(np.mean((theta - reference) ** 2 / (2 * sigma ** 2))) < 3.0  # 1.5
    conductive, expected = coupled["conductive_flux"], lumped["conductive_flux"]
    error = np.hypot(conductive["standard_error"], expected["standard_error"])
    # measured 0.376 +- 0.003 vs 0.367 +- 0.003 (2.1 sigma; batch means underestimate sigma)
    assert abs(conductive["mean"] - expected["mean"]) < 4 * error
    assert 0.3 < conductive["mean"] < 0.45
    # both results carry the bed's structure over their window (pyutils.bed_structure): the
    # amorphous start at gamma_dot = 0.1 stays amorphous and homogeneously sheared
    for result in (coupled, lumped):
        structure = result["structure"]
        assert result["ordered"] is False and structure["q6"] < 0.1
        assert 0.9 < structure["velocity_slope_over_shear_rate"] < 1.1
        assert 0.02 < structure["overlap_mean"] < 0.08 and 4.0 < structure["coordination"] < 6.0


@needs_lammps
def test_a_correlation_with_positions_and_a_longer_interval(tmp_path):
    """Gunn's Nu with the local voidage needs the particles' positions every coupling step
    (the child sends them when the model's fields ask); coupled every 5 DEM steps."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
    fluid = GunnExchange(fluid_conductivity=0.1, reynolds=100.0, prandtl=0.7,
                         fluid_temperature=case.fluid_temperature)
    options = CouplingOptions(coupling_interval=5)
    with LeesEdwardsCoupledBed(case, tmp_path, fluid=fluid, options=options) as bed:
        bed.advance(100)
        ledger = bed.energy_ledger()
        alpha = bed.alpha_rows[bed.alpha_rows > 0]
        assert bed.step_count == 100 and bed.coupling_count == 20
    assert abs(ledger["residual"]) < 1e-10 * abs(ledger["from_top"])
    assert 0.2 < fluid.last_voidage.min() < 0.45 and fluid.last_voidage.max() < 0.7
    assert alpha.max() > 1.05 * alpha.min()


@needs_lammps
def test_errors_in_the_child_surface_here_and_the_bed_goes_on(tmp_path):
    """A LAMMPS error (a bad command, a failing run) raises LammpsChildError with LAMMPS'
    message; a failing fluid model stops the child's run; the bed stays usable and its ledger
    exact."""
    class FailsOnce:
        fields = ()
        calls = 0

        def heat_transfer(self, particles):
            self.calls += 1
            if self.calls == 3:
                return np.ones(3), 350.0
            return 10.0, 350.0

    case = ShearedBedCase(peclet=1.0, biot=2.0, **SMALL)
    with LeesEdwardsCoupledBed(case, tmp_path, fluid=FailsOnce()) as bed:
        with pytest.raises(LammpsChildError, match="Unrecognized fix style 'no_such_style'"):
            bed.command("fix broken all no_such_style")
        bed.command("variable zero equal 0")
        bed.command("variable bad equal 1/v_zero")
        bed.command('fix broken all print 5 "${bad}"')
        with pytest.raises(LammpsChildError, match="Divide by 0"):
            bed.advance(10)
        bed.command("unfix broken")
        with pytest.raises(ValueError, match=r"heat_transfer_coefficient of shape \(3,\)"):
            bed.advance(10)
        # the exchange of step 3 failed; the child, one reading ahead (pipelined), heard of
        # it at its next reading's answer and stopped at the end of step 5
        assert bed.step_count == 5 and bed.coupling_count == 2
        bed.advance(20)
        assert bed.step_count == 25
        ledger = bed.energy_ledger()
        assert abs(ledger["residual"]) < 1e-10 * abs(ledger["from_top"])
        os.kill(bed.child_pid, 9)
        with pytest.raises(LammpsChildError, match="ended with exit code -9"):
            bed.advance(10)


def test_bad_input_raises_before_anything_starts(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"volume_fraction = 0.9 is outside the allowed range"):
        ShearedBedCase(volume_fraction=0.9, **SMALL)
    case = ShearedBedCase(**SMALL)
    with pytest.raises(ValueError, match="case must be"):
        LeesEdwardsCoupledBed({"biot": 1}, tmp_path)
    with pytest.raises(ValueError, match="fluid must provide heat_transfer"):
        LeesEdwardsCoupledBed(case, tmp_path, fluid=object())
    with pytest.raises(ValueError, match="coupling_interval = 0"):
        LeesEdwardsCoupledBed(case, tmp_path, options=CouplingOptions(coupling_interval=0))
    with pytest.raises(ValueError, match="average_strain = 0"):
        measure_lees_edwards(case, tmp_path, settle_strain=1.0, average_strain=0)
    bed = LeesEdwardsCoupledBed(case, tmp_path, options=CouplingOptions(coupling_interval=4))
    with pytest.raises(ValueError, match="multiple of coupling_interval = 4"):
        bed.advance(6)
    with pytest.raises(RuntimeError, match="not started"):
        bed.advance(4)
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setenv("LAMMPS_PYTHON", str(tmp_path / "no-such-python"))
    with pytest.raises(LammpsChildError, match=r"no-such-python.*LAMMPS_PYTHON.*cannot be"):
        bed.start()
    assert list(tmp_path.iterdir()) == []


@needs_lammps
def test_the_child_ends_when_the_parent_dies(tmp_path):
    """The parent dies in the middle of a run (while the child waits for it): the child ends."""
    script = textwrap.dedent(f"""
        import os, sys
        from coupling.lees_edwards import LeesEdwardsCoupledBed
        from liggghts.case import ShearedBedCase

        class DiesHere:
            fields = ()
            def heat_transfer(self, particles):
                print(bed.child_pid, flush=True)
                os._exit(3)

        bed = LeesEdwardsCoupledBed(ShearedBedCase(**{SMALL!r}), sys.argv[1], fluid=DiesHere())
        bed.start()
        bed.advance(10)
    """)
    parent = subprocess.run([sys.executable, "-c", script, str(tmp_path)], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert parent.returncode == 3, parent.stderr
    child = int(parent.stdout.split()[0])
    deadline = time.monotonic() + 20
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def _shared_memory(pid: int) -> list:
    """MPICH's /dev/shm files of process ``pid`` (liggghts.lammps_bed)."""
    return sorted(Path("/dev/shm").glob(f"mpich_shm_{pid:x}_*"))


@needs_lammps
def test_a_child_leaves_no_mpich_shared_memory_behind(tmp_path):
    """MPICH's 1 MB file in /dev/shm goes with the child: the child finalises MPI when it
    quits, and the parent removes the file of a child that was killed before it could."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, **SMALL)
    with LeesEdwardsCoupledBed(case, tmp_path / "quits") as bed:
        bed.advance(4)
        child = bed.child_pid
        assert _shared_memory(child)  # MPICH made it (what the check below would miss)
    assert not _alive(child) and not _shared_memory(child)
    bed = LeesEdwardsCoupledBed(case, tmp_path / "killed").start()
    try:
        bed.advance(4)
        child = bed.child_pid
        os.kill(child, 9)
        with pytest.raises(LammpsChildError):
            bed.advance(4)
    finally:
        bed.close()
    assert not _alive(child) and not _shared_memory(child)
