"""coupling: LIGGGHTS (DEM, the master) + parscale (radial profiles) + a fluid, per Fig. 1.

Public API (see each module):
  coupling.loop.CouplingLoop              the Fig. 1 loop once: a DEM side (coupling.dem) and K
                                          thermal states on its trajectory (coupling.states)
  coupling.lees_edwards.LeesEdwardsCoupledBed  the paper's Lees-Edwards bed on that loop
  coupling.bed.CoupledBed                 the rough-wall LIGGGHTS bed; advance() = Fig. 1
  coupling.bed.CouplingOptions            coupling interval n, nodes, scheme, integrator
  coupling.fluid_exchange.FluidExchange   the one interface for alpha and T_f per particle:
      ConstantExchange, CorrelationExchange (a registered correlation, local voidage;
      GunnExchange: Gunn's), or a fluid model that implements it (coupling.fluid.FluidColumn)
  coupling.exchange                       the pure exchange and id-mapping functions
  coupling.measure.measure_point          run + reduce one point (fluxes Eqs. 9-15);
                  measure_ensemble        K points of one mechanics on one trajectory
  coupling.recommend.recommend_bed        lumped or 1-D particles for a bed (Bi, Pe)
  coupling.recommend.coupling_interval    DEM steps per coupling step the scene needs
  coupling.sweep                          parameter sweeps (grid file, parallel, resumable;
                                          points of one mechanics share a trajectory)
  coupling.fluid.FluidColumn              1-D fluid temperature along y (issue 6)
"""
