# ParScale's side of the case: 10 radial nodes, one heat equation with a convective surface
particle_mesh nGridPoints 10
particle_data number_particles 401  # the particles + 1, as ParScale's own cases count
coupling liggghts

model propertiesThermo heatThermalConductivity_solid
model propertiesThermo heatCapacity_solid
model propertiesThermo heatDensity_solid
model propertiesThermo heatTransferCoeff

modelEqn 1DSpherical heat BC0 1 BC1 2

control outputTimeStep 0.02
control timeStep 1e-5
