"""Advance the small coupled bed STEPS steps on MPI.COMM_WORLD; save temperatures by id.

Used by test_mpi_coupled.py: ``mpirun -np N python mpi_coupled.py OUTDIR STEPS``.
"""
import json
import sys

import numpy as np
from mpi4py import MPI

from coupling.bed import CoupledBed, CouplingOptions
from liggghts.case import ShearedBedCase

comm = MPI.COMM_WORLD
case = ShearedBedCase(length_ratio=4, width_ratio=4, peclet=1.0, biot=2.0, initial_profile="fin")
# split along the flow direction x: sheared particles cross between the ranks all the time
options = CouplingOptions(processor_grid="* 1 1")
with CoupledBed(case, sys.argv[1], comm=comm, options=options) as bed:
    bed.advance(int(sys.argv[2]))
    snapshot = bed.snapshot()
    ledger = bed.energy_ledger()
    counts = comm.gather(bed.engine.nlocal, root=0)
    rebuilds = comm.gather(bed.map_rebuilds, root=0)
if comm.Get_rank() == 0:
    np.save(f"{sys.argv[1]}/surface.npy", snapshot.surface_temperature)
    np.save(f"{sys.argv[1]}/profiles.npy", snapshot.profiles)
    np.save(f"{sys.argv[1]}/positions.npy", snapshot.positions)
    print("RESULT " + json.dumps({"ledger": ledger, "local_counts": counts,
                                  "map_rebuilds": rebuilds}))
