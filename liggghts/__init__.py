"""LIGGGHTS side of the stack: the sheared-bed case, its decks, and an in-process driver.

Public API (see each module):
  liggghts.case.ShearedBedCase   validated case (paper's dimensionless groups + scales)
  liggghts.deck.render_deck      deck + data file from a case
  liggghts.engine.Liggghts       ctypes binding to libliggghts.so.3 (serial or mpi4py)
  liggghts.engine.preflight      child-process check of a deck; raises LiggghtsInputError
  liggghts.bed.ShearedBed        the per-step driver (regions A/C, fluid cooling, sampling)
"""
from liggghts.case import ShearedBedCase, TABLE5  # noqa: F401
