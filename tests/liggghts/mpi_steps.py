"""Advance the small sheared bed STEPS steps on MPI.COMM_WORLD; save T and x by id (rank 0).

Used by test_mpi.py: ``mpirun -np N python mpi_steps.py OUTDIR STEPS``.
"""
import json
import sys

import numpy as np
from mpi4py import MPI

from liggghts.bed import ShearedBed
from liggghts.case import ShearedBedCase

comm = MPI.COMM_WORLD
case = ShearedBedCase(length_ratio=4, width_ratio=4, peclet=1.0, biot=2.0, initial_profile="fin")
with ShearedBed(case, sys.argv[1], comm=comm) as bed:
    bed.advance(int(sys.argv[2]))
    snapshot = bed.snapshot()
    ledger = bed.energy_ledger()
    local = bed.engine.nlocal
    counts = comm.gather(local, root=0)
if comm.Get_rank() == 0:
    np.save(f"{sys.argv[1]}/temperatures.npy", snapshot.temperatures)
    np.save(f"{sys.argv[1]}/positions.npy", snapshot.positions)
    print("RESULT " + json.dumps({"ledger": ledger, "local_counts": counts}))
