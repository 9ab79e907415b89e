"""Lees-Edwards sheared bed in LAMMPS (PyPI ``lammps``), run in its own process.

LIGGGHTS 3.8 here has no Lees-Edwards boundary (triclinic boxes lose periodic contacts), so
the homogeneous shear of the paper (Sect. 4) is run with LAMMPS' GRANULAR package: a fully
periodic triclinic box deformed by ``fix deform xy erate gamma remap v`` (the usual
Lees-Edwards-equivalent shear), ``pair_style granular`` with a linear spring-dashpot
(``hooke k_n eta_n``, ``damping velocity``: Eqs. 1-2 with the case's k_n and eta of Eqs. 16,
41) and tangential stiffness/damping equal to the normal ones, Coulomb friction mu.

Heat: ``heat radius k_s`` gives Q = 2 k_s a_H (T_i - T_j) with the Hertzian contact radius
a_H = sqrt(R_eff delta); Eq. 10 (and LIGGGHTS) use the geometric overlap circle,
a_geo^2 = r delta - delta^2/4 = 2 a_H^2 (1 - delta/(2 d_p)), so k_s = lambda_p sqrt(2 pi)
reproduces Eq. 10 up to a relative error delta/(4 d_p) (< 1 % below 4 % overlap).
Cooling: ``fix add/heat linear T_f alpha S_i`` on every particle (A and C are re-held anyway).
Regions A/C (top/bottom thermal_layer_ratio d_p of the periodic box) are re-set from Python
before every step, exactly as :class:`liggghts.bed.ShearedBed` does.

LAMMPS links MPICH (``libmpi.so.12`` from the PyPI package ``mpich``) and cannot share a process
with LIGGGHTS (OpenMPI): :func:`run_lees_edwards` starts this module as a child with the
interpreter in ``$LAMMPS_PYTHON`` (default: this one) and the MPICH library folder on
LD_LIBRARY_PATH, then reduces the snapshots it saved with :mod:`liggghts.measure` in the parent.
The child needs only numpy and lammps.

Child usage: ``python -m liggghts.lammps_bed CASE.json START.npz OUT.npz SETTLE_STRAIN
AVERAGE_STRAIN SAMPLES_PER_STRAIN [mechanics]`` (START.npz: the start packing's positions, velocities and
temperatures, made by the parent with :func:`liggghts.deck.initial_packing`).
"""
from __future__ import annotations

import atexit
import ctypes
import importlib.util
import json
import math
import os
import subprocess
import sys
import time
import weakref
from pathlib import Path

import numpy as np

from liggghts.case import ShearedBedCase

# ---------------------------------------------------------------------- MPICH's shared memory
# MPICH's MPI_Init (LAMMPS' first instance in a process) makes /dev/shm/mpich_shm_<pid hex>_<n>
# (1 MB; libmpi's name "/mpich_shm_%x_%d") and only MPI_Finalize removes it, which PyPI's
# LAMMPS calls only in lammps.finalize(). Without it every process that opened LAMMPS left
# one behind (45 files after the test suite, measured): a week of sweeps, one child per point,
# would fill /dev/shm, which is memory. So a process that opens LAMMPS finalises MPI at exit
# (:func:`finalize_mpi`), and the parent removes the file of a child that was killed before
# it could (:func:`remove_shared_memory`).
SHARED_MEMORY = Path("/dev/shm")
_open_instances: "weakref.WeakSet" = weakref.WeakSet()
_library: list = []  # the LAMMPS library (ctypes) once an instance was opened here


def opened(lmp):
    """Note a new LAMMPS instance of this process: at exit it is closed and MPI finalised
    (:func:`finalize_mpi`). Returns ``lmp``."""
    if not _library:
        _library.append(lmp.lib)
        atexit.register(finalize_mpi)
    _open_instances.add(lmp)
    return lmp


def finalize_mpi() -> None:
    """Close this process's open LAMMPS instances, then finalise MPI (MPICH removes its
    shared-memory file); nothing where LAMMPS never opened here. No LAMMPS can open after."""
    for lmp in list(_open_instances):
        lmp.close()
    if _library:
        _library.pop().lammps_mpi_finalize()


def remove_shared_memory(pid: int) -> list[Path]:
    """Remove what MPICH left in /dev/shm for the ended process ``pid`` (a LAMMPS child of
    this one, killed before its MPI_Finalize): only files of MPICH's name for that pid and
    owned by this user. Returns what was removed."""
    removed = []
    for path in SHARED_MEMORY.glob(f"mpich_shm_{pid:x}_*"):
        try:
            if path.is_file() and not path.is_symlink() and path.stat().st_uid == os.getuid():
                path.unlink()
                removed.append(path)
        except OSError:
            pass
    return removed


def _box(case: ShearedBedCase) -> tuple[float, float]:
    """(y_low, y_high) of the periodic box: the wall bed's interior, so region B coincides."""
    low = case.bottom_wall_centre + 0.5 * case.particle_diameter
    return low, low + case.bed_height


def deck(case: ShearedBedCase) -> str:
    """LAMMPS commands up to (not including) the atoms."""
    y_low, y_high = _box(case)
    k_s = case.thermal_conductivity * math.sqrt(2.0 * math.pi)
    return f"""
units si
atom_style sphere
atom_modify map array
comm_modify vel yes
newton off
boundary p p p
region box prism 0 {case.box_length!r} {y_low!r} {y_high!r} 0 {case.box_width!r} 0 0 0 units box
create_box 1 box
fix temperature all property/atom temperature heatflow
neighbor {0.2 * case.particle_diameter!r} bin
neigh_modify delay 0
pair_style granular
pair_coeff * * hooke {case.spring_stiffness!r} {case.damping_coefficient!r} tangential linear_history {case.spring_stiffness!r} 1.0 {case.friction!r} damping velocity heat radius {k_s!r}
timestep {case.time_step!r}
"""


def open_lammps(case: ShearedBedCase, positions, velocities):
    """A LAMMPS instance (in a process without LIGGGHTS) holding the bed spheres at
    ``positions`` with ``velocities``, ids 1..n: the deck above, NVE for spheres, heat/flow,
    and the Lees-Edwards shear (fix deform xy erate gamma remap v). No cooling fix."""
    from lammps import lammps  # only in the child: MPICH must not meet LIGGGHTS' OpenMPI

    positions, velocities = np.asarray(positions, float), np.asarray(velocities, float)
    lmp = opened(lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"]))
    lmp.commands_string(deck(case))
    n = len(positions)
    lmp.create_atoms(n, list(range(1, n + 1)), [1] * n, positions.ravel().tolist(),
                     velocities.ravel().tolist())
    lmp.commands_string(f"""
set type 1 diameter {case.particle_diameter!r}
set type 1 density {case.particle_density!r}
fix integrate all nve/sphere
fix heat all heat/flow constant {case.heat_capacity!r}
fix deform all deform 1 xy erate {case.shear_rate!r} remap v flip yes
""")
    return lmp


def _child(case_file: str, start_file: str, output: str, settle: float, average: float,
           per_strain: float, heat: bool = True):
    case = ShearedBedCase.from_mapping(json.loads(Path(case_file).read_text()))
    start = np.load(start_file)  # the parent's packing: the child has no scipy to make one
    positions, velocities = start["positions"], start["velocities"]
    temperatures = start["temperatures"]
    lmp = open_lammps(case, positions, velocities)
    n = len(positions)
    if case.biot > 0:
        conductance = case.heat_transfer_coefficient * case.particle_surface
        lmp.command(f"fix cool all add/heat linear {case.fluid_temperature!r} {conductance!r}")
    lmp.command("run 0")

    def local(name):
        """numpy view of a per-atom array over the local atoms only (it also spans ghosts)."""
        return lmp.numpy.extract_atom(name)[:lmp.extract_global("nlocal")]

    ids = local("id")
    local("temperature")[:] = temperatures[ids - 1]
    low, high = case.region_b_bounds
    c_p = case.heat_capacity
    conductance = case.heat_transfer_coefficient * case.particle_surface
    ledger = {"clamp_top": 0.0, "clamp_bottom": 0.0, "transferred": 0.0}

    def advance(steps):
        """``steps`` DEM steps: one at a time with A/C held (heat), or one run (mechanics)."""
        if heat:
            for _ in range(steps):
                step()
        elif steps:
            lmp.command(f"run {steps} start 0 stop {final_step} post no")

    def step():
        y = local("x")[:, 1]
        mass = local("rmass")
        temperature = local("temperature")
        top, bottom = y >= high, y <= low
        centre = ~(top | bottom)
        ledger["clamp_top"] += c_p * float(np.dot(mass[top], case.temperature_top
                                                  - temperature[top]))
        ledger["clamp_bottom"] += c_p * float(np.dot(mass[bottom], case.temperature_bottom
                                                     - temperature[bottom]))
        temperature[top] = case.temperature_top
        temperature[bottom] = case.temperature_bottom
        ledger["transferred"] += case.time_step * conductance * float(
            np.sum(temperature[centre] - case.fluid_temperature))
        # start/stop: fix deform measures its strain from the start of the whole sequence.
        # "pre no" must not be used: fix deform then never changes the box (measured: tilt
        # stays 0); "pre yes" costs about one extra force evaluation per call
        lmp.command(f"run 1 start 0 stop {final_step} post no")

    steps_per_strain = case.steps_per_strain
    every = max(int(round(steps_per_strain / per_strain)), 1)
    samples = max(int(round(average * per_strain)), 4)
    final_step = int(round(settle * steps_per_strain)) + samples * every
    advance(int(round(settle * steps_per_strain)))
    record = {name: [] for name in ("ids", "positions", "velocities", "radii", "masses",
                                    "temperatures", "step")}
    ledgers = []
    total = int(round(settle * steps_per_strain))
    for _ in range(samples):
        advance(every)
        total += every
        order = np.argsort(local("id"))
        for name, key in (("id", "ids"), ("x", "positions"), ("v", "velocities"),
                          ("radius", "radii"), ("rmass", "masses"),
                          ("temperature", "temperatures")):
            record[key].append(local(name)[order].copy())
        record["step"].append(total)
        ledgers.append(dict(ledger))
    lost = n - lmp.get_natoms()
    np.savez(output, ledgers=json.dumps(ledgers), lost=lost,
             **{k: np.array(v) for k, v in record.items()})
    lmp.close()


def _interpreter() -> tuple[str, dict]:
    """The LAMMPS Python (``$LAMMPS_PYTHON`` or this one) and a child environment for it."""
    python = os.environ.get("LAMMPS_PYTHON", sys.executable)
    environment = dict(os.environ)
    library = Path(python).absolute().parent.parent / "lib"  # the venv, not the symlink target
    environment["LD_LIBRARY_PATH"] = f"{library}:{environment.get('LD_LIBRARY_PATH', '')}"
    environment["PYTHONPATH"] = f"{Path(__file__).resolve().parent.parent}:" \
                                f"{environment.get('PYTHONPATH', '')}"
    for key in [key for key in environment if key.startswith(("OMPI_", "PMIX_"))]:
        del environment[key]
    return python, environment


def require_lammps() -> None:
    """Refuse (ValueError, exit 2) before anything is written when PyPI's LAMMPS cannot run:
    ``$LAMMPS_PYTHON`` unset with no ``lammps`` in this interpreter, not an executable, or
    unable to import ``lammps``."""
    python = os.environ.get("LAMMPS_PYTHON")
    hint = ("set LAMMPS_PYTHON to the python of the LAMMPS venv (tools/setup.sh makes it: "
            "LAMMPS_PYTHON=$PWD/.venv-lammps/bin/python)")
    if python is None:
        if importlib.util.find_spec("lammps") is None:
            raise ValueError(f"the Lees-Edwards engine needs LAMMPS from PyPI and this "
                             f"interpreter has none: {hint}")
        return
    if not (Path(python).is_file() and os.access(python, os.X_OK)):
        raise ValueError(f"LAMMPS_PYTHON = {python} is not an executable file: {hint}")
    done = subprocess.run([python, "-c", "import lammps"], capture_output=True, text=True,
                          timeout=120, env=_interpreter()[1])
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        raise ValueError(f"LAMMPS_PYTHON = {python} cannot import lammps ({last}): {hint}")


def load_here() -> None:
    """Make PyPI's LAMMPS importable in this process (the project's venv): MPICH's
    ``libmpi.so.12`` from the LAMMPS venv loaded globally, its site-packages appended to
    ``sys.path`` (after this venv's own numpy). Refused (RuntimeError) once OpenMPI or
    LIGGGHTS is in this process: the two MPIs cannot share one (platform notes); and once
    LAMMPS is here, LIGGGHTS refuses to open (liggghts.engine.lammps_loaded_here)."""
    maps = Path("/proc/self/maps").read_text()
    if "libmpi.so.40" in maps or "libliggghts" in maps:
        raise RuntimeError("LAMMPS cannot run in this process: OpenMPI or LIGGGHTS is loaded "
                           "here already (run the Lees-Edwards bed in its child process)")
    python, _ = _interpreter()
    venv = Path(python).absolute().parent.parent
    library = venv / "lib" / "libmpi.so.12"
    site = venv / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    if not library.is_file() or not (site / "lammps").is_dir():
        raise RuntimeError(f"no LAMMPS for this Python in {venv} ($LAMMPS_PYTHON): needs "
                           f"{library} and {site / 'lammps'}")
    # an OpenMPI job's variables, inherited from a parent that ran one, make MPICH's MPI_Init
    # abort ("unsupported PMI version PMIx"): this process is in no such job (checked above)
    for key in [key for key in os.environ if key.startswith(("OMPI_", "PMIX_"))]:
        del os.environ[key]
    ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
    if str(site) not in sys.path:
        sys.path.append(str(site))


def lammps_available() -> bool:
    """Whether the LAMMPS interpreter can open LAMMPS with the GRANULAR package."""
    python, environment = _interpreter()
    try:
        done = subprocess.run([python, "-c", "from lammps import lammps; "
                               "lmp = lammps(cmdargs=['-log','none','-screen','none']); "
                               "print(lmp.has_package('GRANULAR')); lmp.finalize()"],
                              capture_output=True, text=True, timeout=60, env=environment)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0 and done.stdout.strip().endswith("True")


def run_lees_edwards(case: ShearedBedCase, directory: str | Path, *, settle_strain: float,
                     average_strain: float, samples_per_strain: float = 2.0,
                     timeout: float = 3000.0, heat: bool = True) -> dict:
    """Run the Lees-Edwards bed of ``case`` in a LAMMPS child; reduce as measure_point does.

    ``heat=False``: mechanics only (no A/C clamps from Python, LAMMPS runs between samples
    in one ``run``, several times faster): the result holds the structure of the bed
    (:mod:`pyutils.bed_structure`, ``structure`` and ``ordered``), not the fluxes."""
    # why: the LAMMPS child (.venv-lammps: numpy, no scipy) imports this module; these need scipy
    from liggghts.bed import Snapshot
    from liggghts.deck import initial_packing
    from liggghts.measure import reduce_snapshots

    if heat:
        case.require_printed_contact_law("the lumped LAMMPS bed")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    case_file = directory / "case.json"
    case_file.write_text(json.dumps(case.to_dict()))
    output = directory / "snapshots.npz"
    # the start packing (the bed spheres alone, periodic in y) is made here, before LAMMPS
    packing = initial_packing(case, boundary="periodic")
    start_file = directory / "start.npz"
    np.savez(start_file, positions=packing.positions, velocities=packing.velocities,
             temperatures=packing.temperatures)
    python, environment = _interpreter()
    started = time.perf_counter()
    child = subprocess.Popen([python, "-m", "liggghts.lammps_bed", str(case_file),
                              str(start_file), str(output), str(settle_strain),
                              str(average_strain), str(samples_per_strain)]
                             + ([] if heat else ["mechanics"]), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=environment)
    try:
        _, stderr = child.communicate(timeout=timeout)
    except BaseException:  # a timeout or a signal here: the child goes too
        child.kill()
        child.communicate()
        raise
    finally:
        remove_shared_memory(child.pid)  # a killed child's MPICH file
    if child.returncode != 0:
        raise RuntimeError(f"LAMMPS child failed ({child.returncode}): {stderr[-3000:]}")
    wall = time.perf_counter() - started
    data = np.load(output)
    ledgers = json.loads(str(data["ledgers"]))
    snapshots = []
    for index in range(len(data["step"])):
        n = len(data["ids"][index])
        snapshots.append(Snapshot(
            int(data["step"][index]), float(data["step"][index]) * case.time_step,
            data["ids"][index], np.ones(n, int), data["positions"][index],
            data["velocities"][index], data["radii"][index], data["masses"][index],
            data["temperatures"][index], np.zeros(n), ledgers[index]))
    if not heat:
        return _structure_only(case, snapshots, wall, settle_strain, int(data["lost"]))
    result = reduce_snapshots(case, snapshots, wall_time=wall, settle_strain=settle_strain,
                              steps=int(data["step"][-1]))
    result["engine"] = "LAMMPS Lees-Edwards (fix deform xy remap v)"
    result["lost_atoms"] = int(data["lost"])
    return result


def _structure_only(case: ShearedBedCase, snapshots, wall: float, settle_strain: float,
                    lost: int) -> dict:
    """The result of a mechanics-only run: the structure of region B over the samples."""
    from pyutils import bed_structure  # why: scipy; not in the LAMMPS child's .venv-lammps

    box = [case.box_length, case.box_height, case.box_width]
    samples = [bed_structure.snapshot_structure(snap.positions, snap.radii, box,
                                                case.region_b_bounds, velocities=snap.velocities)
               for snap in snapshots]
    structure = bed_structure.window_structure(samples, case.shear_rate)
    structure["q6_series"] = [sample.q6 for sample in samples]
    return {"case": case.to_dict(), "engine": "LAMMPS Lees-Edwards (fix deform xy remap v), "
            "mechanics only", "wall_time_s": wall, "settle_strain": settle_strain,
            "steps": int(snapshots[-1].step), "strain": [snap.time * case.shear_rate
                                                          for snap in snapshots],
            "lost_atoms": lost, "structure": structure, "ordered": structure["ordered"]}


if __name__ == "__main__":
    _child(sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5]),
           float(sys.argv[6]), heat=(sys.argv[7:] != ["mechanics"]))
