"""Single-sphere conjugate heat transfer with OpenFOAM: generate, run, post-process.

The scene of the paper's Sect. 3.2 (Figs. 2-3, Table 3): a sphere of diameter d_p, initially at
theta = 1, cools in a uniform stream at theta = 0 entering with Reynolds number Re. The case is
an axisymmetric wedge (see openfoam_cases/sphere_cht/README.md for why that suffices, measured
against the 3-D quarter domain that ``geometry="3d"`` generates from the same templates), generated
from :class:`SphereChtParameters` by copying the templates of ``openfoam_cases/sphere_cht`` and
rewriting their dictionaries with PyFoam; ``./Allrun`` in the generated folder runs it.

Units: SI, scaled so that d_p = 1 m, U_inf = 1 m/s and rho_f = 1 kg/m^3. Then the dynamic
viscosity is mu = 1/Re, the fluid conductivity lambda_f = mu Cp_f / Pr and the particle's
lambda_p = (lambda_p/lambda_f) lambda_f; temperatures are T = 300 K + 100 K theta (positive
kelvin, as the thermophysical models need). The particle's thermal diffusivity (paper Eq. 7) is
a_p = lambda_p / (rho_p Cp_p), and the Fourier number Fo = a_p t / R^2 with R = d_p/2, the
convention of :func:`pyutils.analytical.sphere_cooling_mean_theta`.

Derived quantities follow the paper: Bi = alpha d_p / lambda_p (Eq. 21) and
Nu = alpha d_p / lambda_f, so Bi = Nu lambda_f / lambda_p.

The package follows a case through its life: :mod:`.parameters` (the validated inputs),
:mod:`.mesh` (blockMesh entries), :mod:`.case` (the generated folder), :mod:`.run`
(chtMultiRegionFoam and the coupling-iteration check), :mod:`.post` (series, Nu, VTK, surface
profile; the pictures are drawn by ``stages/sphere_cht_pictures.py``); :mod:`.cli` is ``python -m pyutils.sphere_cht``. Every public name is re-exported
here, so ``from pyutils import sphere_cht; sphere_cht.run_case(...)`` keeps working.
"""
from pyutils.sphere_cht.parameters import (DIAMETER, VELOCITY, FLUID_DENSITY, FLUID_HEAT_CAPACITY,
                                           GEOMETRIES, REFERENCE_TEMPERATURE, TEMPERATURE_SCALE,
                                           SphereChtParameters, COUPLING_TOLERANCE,
                                           estimated_contraction, default_outer_correctors)
from pyutils.sphere_cht.mesh import (_graded_count, mesh_counts, blockmesh_entries, CORE_3D,
                                     blockmesh_entries_3d)
from pyutils.sphere_cht.case import CASE_TOOLS, TEMPLATE, generate_case
from pyutils.sphere_cht.run import (coupling_contraction, interface_mismatch, run_case,
                                    run_generated_case)
from pyutils.sphere_cht.post import (read_function_object, time_series, energy_balance,
                                     steady_nusselt, one_d_mean_theta, max_deviation, export_vtk,
                                     surface_profile)
from pyutils.sphere_cht.cli import main

__all__ = ["DIAMETER", "VELOCITY", "FLUID_DENSITY", "FLUID_HEAT_CAPACITY", "GEOMETRIES",
           "REFERENCE_TEMPERATURE", "TEMPERATURE_SCALE", "SphereChtParameters",
           "COUPLING_TOLERANCE", "estimated_contraction", "default_outer_correctors",
           "mesh_counts", "blockmesh_entries", "CORE_3D", "blockmesh_entries_3d", "TEMPLATE",
           "CASE_TOOLS", "generate_case", "coupling_contraction", "interface_mismatch",
           "run_case", "run_generated_case", "read_function_object", "time_series",
           "energy_balance", "steady_nusselt", "one_d_mean_theta", "max_deviation",
           "export_vtk", "surface_profile", "main"]
