"""Time averages of independent small sheared beds (one per seed) on MPI.COMM_WORLD.

Used by test_mpi.py: ``mpirun -np N python mpi_ensemble.py OUTDIR SETTLE AVERAGE SEED...``
(SETTLE, AVERAGE in strain units). For every seed a fresh bed (vacancies, start velocities
and wall roughness drawn from the seed) is sheared SETTLE strain units, then averaged over
AVERAGE: prints one ``RESULT`` JSON line (rank 0) with, per seed,
  flux_top, flux_bottom: heat the clamps feed into A / take from C per cross-section over the
      window, over |q_s| (exact time integrals from the energy ledger),
  transferred: heat region B gives the fluid over the window, over |q_s| x cross-section,
  theta_edges: mean T - T_f of the bed particles in the top and bottom quarter of B (sampled),
  within_error: batch-means standard errors of the sampled series (8 batches), one run each,
and the local atom counts of the last bed.
"""
import json
import sys

import numpy as np
from mpi4py import MPI

from liggghts.bed import ShearedBed
from liggghts.case import ShearedBedCase

comm = MPI.COMM_WORLD
folder, settle, average = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
seeds = [int(seed) for seed in sys.argv[4:]]
SAMPLES = 16
runs = []
for seed in seeds:
    case = ShearedBedCase(length_ratio=4, width_ratio=4, peclet=1.0, biot=2.0,
                          initial_profile="fin", seed=seed)
    area = case.box_length * case.box_width
    q_s = abs(case.reference_flux)
    low, high = case.region_b_bounds
    quarter = 0.25 * (high - low)
    every = int(round(average * case.steps_per_strain / SAMPLES))
    with ShearedBed(case, f"{folder}/seed{seed}", comm=comm) as bed:
        bed.advance(int(round(settle * case.steps_per_strain)))
        first = bed.energy_ledger()
        series, top, bottom = [], [], []
        for _ in range(SAMPLES):
            bed.advance(every)
            ledger = bed.energy_ledger()
            snap = bed.snapshot()
            top.append(ledger["clamp_top"])
            bottom.append(ledger["clamp_bottom"])
            if snap is not None:
                y, theta = snap.positions[:, 1], snap.temperatures - case.fluid_temperature
                bed_atoms = snap.types == 1
                upper = bed_atoms & (y > high - quarter) & (y < high)
                lower = bed_atoms & (y < low + quarter) & (y > low)
                series.append((theta[upper].mean(), theta[lower].mean()))
        last = bed.energy_ledger()
        counts = comm.gather(bed.engine.nlocal, root=0)
    duration = SAMPLES * every * case.time_step
    if comm.Get_rank() == 0:
        series = np.array(series)
        # the clamp powers per sampling interval, for a within-run error of the flux
        top_power = np.diff(np.concatenate([[first["clamp_top"]], top])) / (every * case.time_step)
        within = {"flux_top": float(np.std(top_power.reshape(8, -1).mean(axis=1), ddof=1)
                                    / np.sqrt(8) / (area * q_s)),
                  "theta_top": float(np.std(series[:, 0].reshape(8, -1).mean(axis=1), ddof=1)
                                     / np.sqrt(8)),
                  "theta_bottom": float(np.std(series[:, 1].reshape(8, -1).mean(axis=1),
                                               ddof=1) / np.sqrt(8))}
        runs.append({
            "seed": seed,
            "flux_top": (last["clamp_top"] - first["clamp_top"]) / duration / (area * q_s),
            "flux_bottom": -(last["clamp_bottom"] - first["clamp_bottom"]) / duration
            / (area * q_s),
            "transferred": (last["transferred"] - first["transferred"]) / duration
            / (area * q_s),
            "theta_top": float(series[:, 0].mean()), "theta_bottom": float(series[:, 1].mean()),
            "within_error": within, "local_counts": counts})
if comm.Get_rank() == 0:
    print("RESULT " + json.dumps({"ranks": comm.Get_size(), "runs": runs}), flush=True)
