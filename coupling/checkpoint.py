"""The checkpoint of a coupled sheared-bed point: one file, written atomically, read back.

A long point (gamma_dot = 1e-4 is ~400,000 DEM steps per strain unit) outlives a session;
:func:`coupling.measure.measure_point` writes ``checkpoint.npz`` in the run folder every
``checkpoint_steps`` DEM steps (a schedule in steps, not wall time, so that a run's trajectory
does not depend on the machine's speed) and, when it finds one made with the same parameters,
resumes from it by itself. One ``.npz`` (numpy's zip of arrays, no pickle) holds:

=====================  =====================================================================
``fingerprint``        JSON of what makes the result (case, options, sampling plan, bed type);
                       a checkpoint with another fingerprint is ignored and replaced
``dem_restart``        the DEM's own restart file as bytes (LAMMPS ``write_restart``: atoms,
                       velocities, angular velocities, the triclinic box of the Lees-Edwards
                       shear, contact history, per-atom temperature)
``solver.*``           parscale's :meth:`~parscale.ParticleHeatSolver.checkpoint` (every radial
                       profile, time, boundary heat, the integrator's history)
``bed.*``              the coupling's accumulators: heat from A and C, contact heat, the
                       ledger's start values, step and coupling counts, the surface
                       temperatures last sent and the heights of the last coupling step
``sampling``           JSON: :meth:`pyutils.bed_sampling.Samples.state` (every sample so far),
                       the ledger series, chunks done, CPU and wall time spent
=====================  =====================================================================

Written to a temporary file in the same folder and renamed over the old one (``os.replace``),
so a kill at any moment leaves the previous checkpoint or the new one, never half of one.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pyutils.io import write_atomic

FORMAT = "particlebed-heat coupled point checkpoint 1"


def save(path: str | Path, *, fingerprint: str, dem_restart: bytes, solver: dict, bed: dict,
         sampling: dict) -> Path:
    """Write the checkpoint ``path`` atomically (see the module docstring for the parts)."""
    flat = {"format": np.array(FORMAT), "fingerprint": np.array(fingerprint),
            "dem_restart": np.frombuffer(dem_restart, dtype=np.uint8),
            "sampling": np.array(json.dumps(sampling))}
    for prefix, part in (("solver", solver), ("bed", bed)):
        for key, value in part.items():
            flat[f"{prefix}.{key}"] = np.asarray(value)

    def write(temporary: str) -> None:
        with open(temporary, "wb") as stream:
            # compressed: an ensemble's sampling record (every state's samples, JSON) is most
            # of it (K = 21 at 1,100 spheres: 16 of 19 MB, 4.3 MB compressed, 0.6 s)
            np.savez_compressed(stream, **flat)

    return write_atomic(path, write)


def load(path: str | Path, fingerprint: str) -> dict | None:
    """The parts of the checkpoint ``path`` if it exists and has ``fingerprint``; else None."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as stored:
            if str(stored["format"]) != FORMAT or str(stored["fingerprint"]) != fingerprint:
                return None

            def part(prefix):
                return {key[len(prefix) + 1:]: (stored[key] if stored[key].ndim
                                                else stored[key].item())
                        for key in stored.files if key.startswith(prefix + ".")}

            parts = {"dem_restart": stored["dem_restart"].tobytes(), "solver": part("solver"),
                     "bed": part("bed"), "sampling": json.loads(str(stored["sampling"]))}
    except (OSError, ValueError, KeyError):  # unreadable: start afresh (it gets replaced)
        return None
    for prefix in ("solver", "bed"):  # a readable file with NaN temperatures is damaged
        for key, value in parts[prefix].items():
            array = np.asarray(value)
            if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
                raise ValueError(f"checkpoint {path} is damaged: {prefix}.{key} holds "
                                 f"non-finite values; delete it to run the point from its "
                                 f"start")
    return parts
