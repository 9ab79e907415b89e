"""coupling: LIGGGHTS (DEM, the master) + parscale (radial profiles) + a fluid, per Fig. 1.

Public API (see each module):
  coupling.bed.CoupledBed                 the coupled sheared bed; advance() = Fig. 1 per step
  coupling.bed.CouplingOptions            coupling interval n, nodes, scheme, integrator
  coupling.fluid_exchange.FluidExchange   the one interface for alpha and T_f per particle:
      ConstantExchange, CorrelationExchange (a registered correlation, local voidage;
      GunnExchange: Gunn's), or a fluid model that implements it (coupling.fluid.FluidColumn)
  coupling.exchange                       the pure exchange and id-mapping functions
  coupling.measure.measure_point          run + reduce one point (fluxes Eqs. 9-15)
  coupling.recommend.recommend_bed        lumped or 1-D particles for a bed (Bi, Pe)
  coupling.sweep                          parameter sweeps (grid file, parallel, resumable)
  coupling.fluid.FluidColumn              1-D fluid temperature along y (issue 6)
"""
