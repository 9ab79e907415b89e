"""Sphere CHT, life stage 3: the case folder, generated from the templates in
``openfoam_cases/sphere_cht`` (:data:`TEMPLATE`) with PyFoam."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from pyutils.io import adopt_folder, claim_folder, copy_template, write_json_atomic
from pyutils.openfoam import CASES, generated_case
from pyutils.sphere_cht.mesh import blockmesh_entries, blockmesh_entries_3d, mesh_counts
from pyutils.sphere_cht.parameters import (DIAMETER, FLUID_DENSITY, FLUID_HEAT_CAPACITY,
                                          REFERENCE_TEMPERATURE, TEMPERATURE_SCALE, VELOCITY,
                                          SphereChtParameters)

#: The case templates under version control.
TEMPLATE = CASES / "sphere_cht"
#: The shell helpers every case sources (replace the missing RunFunctions).
CASE_TOOLS = TEMPLATE.parent / "tools"


# ----- case generation ----------------------------------------------------------------------
#: Files and folders a run makes; never copied from the template folder.
_RUN_OUTPUTS = ("0", "processor*", "postProcessing", "VTK", "log.*", "polyMesh", "cellToRegion*",
                "[1-9]*", "0.[0-9]*", "parameters.json", ".tools", "results.json")


def _set(path: Path, entries: dict) -> None:
    """Rewrite entries of one OpenFOAM dictionary with PyFoam; keys are '/'-separated paths."""
    # why: PyFoam (~0.3 s to import) only when a case is written, not at CLI start-up
    from PyFoam.RunDictionary.ParsedParameterFile import ParsedParameterFile

    dictionary = ParsedParameterFile(str(path))
    for key, value in entries.items():
        *parents, last = key.split("/")
        node = dictionary
        for parent in parents:
            node = node[parent]
        node[last] = value
    dictionary.writeFile()


def generate_case(parameters: SphereChtParameters, directory: str | os.PathLike,
                  template: str | os.PathLike = TEMPLATE, *, force: bool = True) -> Path:
    """Write a runnable case for ``parameters`` into ``directory``.

    ``directory`` may be absent, empty, or a case this function made earlier (it carries
    :data:`pyutils.io.STAMP`), which ``force=True`` replaces; any other non-empty folder is
    refused with :class:`pyutils.io.FolderNotOurs` (a ValueError) naming it, and nothing in it
    is touched (see :func:`pyutils.io.claim_folder`).

    The template's dictionaries are copied and the parameter-dependent entries rewritten with
    PyFoam's ParsedParameterFile; ``parameters.json`` records what made the case. Run it with
    :func:`run_case` (or ``./Allrun [-np N]`` inside it).
    """
    parameters.validate()
    adopt_folder(directory, generated_case)  # a case generated before the stamps
    directory = claim_folder(directory, force=force)
    copy_template(template, directory, ignore=shutil.ignore_patterns(*_RUN_OUTPUTS))
    (directory / ".tools").write_text(str(CASE_TOOLS) + "\n")

    blockmesh = (blockmesh_entries_3d(parameters) if parameters.geometry == "3d"
                 else blockmesh_entries(parameters))
    _set(directory / "system" / "blockMeshDict", blockmesh)
    _set(directory / "constant" / "fluid" / "thermophysicalProperties", {
        "mixture/equationOfState/rho": FLUID_DENSITY,
        "mixture/thermodynamics/Cp": FLUID_HEAT_CAPACITY,
        "mixture/transport/mu": parameters.fluid_viscosity,
        "mixture/transport/Pr": parameters.prandtl,
    })
    _set(directory / "constant" / "solid" / "thermophysicalProperties", {
        "mixture/equationOfState/rho": parameters.particle_density,
        "mixture/thermodynamics/Cp": FLUID_HEAT_CAPACITY,
        "mixture/transport/kappa": parameters.particle_conductivity,
    })
    _set(directory / "flow" / "constant" / "transportProperties",
         {"nu": parameters.fluid_viscosity / FLUID_DENSITY})
    inlet = f"uniform ({VELOCITY:.12g} 0 0)"
    for path in (directory / "flow" / "0.orig" / "U", directory / "0.orig" / "fluid" / "U"):
        _set(path, {"boundaryField/inlet/value": inlet, "internalField": inlet})
    fluid_temperature = f"uniform {REFERENCE_TEMPERATURE:.12g}"
    solid_temperature = f"uniform {REFERENCE_TEMPERATURE + TEMPERATURE_SCALE:.12g}"
    _set(directory / "0.orig" / "fluid" / "T", {
        "internalField": fluid_temperature, "boundaryField/inlet/value": fluid_temperature,
        "boundaryField/fluid_to_solid/value": fluid_temperature})
    _set(directory / "0.orig" / "solid" / "T", {
        "internalField": solid_temperature,
        "boundaryField/solid_to_fluid/value": solid_temperature})
    time_step = float(parameters.time_from_fourier(parameters.fourier_step))
    steps = round(parameters.fourier_end / parameters.fourier_step)
    requested = max(1, min(steps, round(parameters.write_fourier / parameters.fourier_step)))
    # the largest interval not above the requested one that divides the run, so that the end
    # time is always written (reconstructPar and the pictures need it)
    write_every = max(divisor for divisor in range(1, requested + 1) if steps % divisor == 0)
    _set(directory / "system" / "controlDict", {
        "deltaT": time_step,
        "endTime": steps * time_step,
        "writeControl": "timeStep",
        "writeInterval": write_every,
    })
    _set(directory / "system" / "fvSolution",
         {"PIMPLE/nOuterCorrectors": parameters.outer_correctors})
    counts = mesh_counts(parameters)

    write_json_atomic(directory / "parameters.json", {
        "parameters": parameters.as_dict(),
        "derived": {
            "fluid_viscosity": parameters.fluid_viscosity,
            "fluid_conductivity": parameters.fluid_conductivity,
            "particle_conductivity": parameters.particle_conductivity,
            "particle_density": parameters.particle_density,
            "heat_capacity": FLUID_HEAT_CAPACITY,
            "particle_diffusivity": parameters.particle_diffusivity,
            "time_step": time_step, "steps": steps, "end_time": steps * time_step,
            "diameter": DIAMETER, "velocity": VELOCITY, "fluid_density": FLUID_DENSITY,
            "reference_temperature": REFERENCE_TEMPERATURE,
            "temperature_scale": TEMPERATURE_SCALE,
        },
        "mesh": counts,
    })
    return directory
