"""Shared helpers for the LIGGGHTS tests: tiny decks written into tmp folders."""
import shutil

import pytest

needs_liggghts = pytest.mark.skipif(shutil.which("liggghts") is None,
                                    reason="Debian's liggghts binary is not installed")

#: two spheres of diameter 1 m, density 1, one type, no integrator (they stay put)
TWO_SPHERES = """\
atom_style granular
atom_modify map array
communicate single vel yes
newton off
boundary f f f
units si
soft_particles yes
region box block -2 3 -2 2 -2 2 units box
create_box 1 box
neighbor 0.1 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 1e4
fix m2 all property/global poissonsRatio peratomtype 0.45
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.9
fix m4 all property/global coefficientFriction peratomtypepair 1 0.1
fix m5 all property/global characteristicVelocity scalar 1.0
fix m6 all property/global thermalConductivity peratomtype {conductivity}
fix m7 all property/global thermalCapacity peratomtype {capacity}
pair_style gran model hooke tangential history
pair_coeff * *
timestep {time_step}
create_atoms 1 single 0 0 0 units box
create_atoms 1 single {distance} 0 0 units box
set type 1 diameter 1.0 density 1.0
fix heat all heat/gran/conduction initial_temperature 300
"""
