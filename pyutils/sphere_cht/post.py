"""Sphere CHT, life stage 5: post-processing (function-object series, energy balance, steady
Nu, deviation from the 1-D model) and the fields (VTK export, surface profile, Fig. 3-like
pictures: stages/sphere_cht_pictures.py)."""
from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np

from pyutils import openfoam
from pyutils.analytical import sphere_cooling_mean_theta
from pyutils.sphere_cht.parameters import (DIAMETER, FLUID_HEAT_CAPACITY, REFERENCE_TEMPERATURE,
                                          TEMPERATURE_SCALE, SphereChtParameters)


# ----- running ------------------------------------------------------------------------------
def read_function_object(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """Columns and rows of an OpenFOAM function-object ``.dat`` file (header from the last
    ``#`` line); a restarted run's repeated times keep their last value."""
    path = Path(path)
    names, rows = [], []
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            names = line.lstrip("#").split("\t") if "\t" in line else line.lstrip("#").split()
            names = [name.strip() for name in names if name.strip()]
            continue
        if line.strip():
            rows.append([float(value) for value in line.split()])
    data = np.array(rows, dtype=float)
    if data.size == 0:
        raise ValueError(f"{path} holds no data")
    _, last = np.unique(data[::-1, 0], return_index=True)
    data = data[::-1][last]
    return names, data[np.argsort(data[:, 0])]


def _series(case: Path, name: str, kind: str, region: str = "solid") -> np.ndarray:
    folder = case / "postProcessing" / region / name / "0"
    _, data = read_function_object(folder / kind)
    return data


def time_series(case: str | os.PathLike, parameters: SphereChtParameters) -> dict:
    """The heat stage's per-step output as dimensionless series (full sphere, not the wedge).

    Keys: time [s], fourier, theta_mean (volume-averaged solid theta), theta_surface (surface
    average), theta_surface_min/max, non_uniformity ((max - min)/mean of the surface theta),
    heat_rate [W] leaving the sphere (solid side of the interface), fluid_heat_rate [W] entering
    the fluid there, heat_flux [W/m^2] surface average, nusselt(t) =
    q d_p / (lambda_f (T_s - T_inf)) with T_s the mean surface temperature, and the solid
    volume and surface [m^3, m^2] of the faceted mesh.
    """
    case = Path(case)
    full = parameters.sector_factor
    mean = _series(case, "solidAverage", "volFieldValue.dat")
    average = _series(case, "surfaceAverage", "surfaceFieldValue.dat")
    minimum = _series(case, "surfaceMinimum", "surfaceFieldValue.dat")
    maximum = _series(case, "surfaceMaximum", "surfaceFieldValue.dat")
    rate = _series(case, "surfaceHeatRate", "surfaceFieldValue.dat")
    fluid_rate = _series(case, "fluidHeatRate", "surfaceFieldValue.dat", region="fluid")
    steps = min(len(mean), len(average), len(minimum), len(maximum), len(rate), len(fluid_rate))
    time = mean[:steps, 0]
    for other in (average, minimum, maximum, rate, fluid_rate):
        if not np.allclose(other[:steps, 0], time, rtol=1e-9, atol=1e-12):
            raise ValueError(f"function-object outputs of {case} are not on the same time steps")

    def theta(temperature):
        return (temperature - REFERENCE_TEMPERATURE) / TEMPERATURE_SCALE

    header = (case / "postProcessing" / "solid" / "solidAverage" / "0" / "volFieldValue.dat")
    volume = float(re.search(r"# Volume\s*:\s*(\S+)", header.read_text()).group(1)) * full
    surface_header = (case / "postProcessing" / "solid" / "surfaceAverage" / "0"
                      / "surfaceFieldValue.dat").read_text()
    area = float(re.search(r"# Area\s*:\s*(\S+)", surface_header).group(1)) * full
    theta_surface = theta(average[:steps, 1])
    heat_flux = -average[:steps, 2]  # wallHeatFlux is positive into the solid
    with np.errstate(divide="ignore", invalid="ignore"):
        nusselt = heat_flux * DIAMETER / (parameters.fluid_conductivity * TEMPERATURE_SCALE
                                          * theta_surface)
        non_uniformity = (theta(maximum[:steps, 1]) - theta(minimum[:steps, 1])) / theta_surface
    return {
        "time": time, "fourier": parameters.fourier_from_time(time),
        "theta_mean": theta(mean[:steps, 1]), "theta_surface": theta_surface,
        "theta_surface_min": theta(minimum[:steps, 1]),
        "theta_surface_max": theta(maximum[:steps, 1]),
        "non_uniformity": non_uniformity, "heat_rate": -rate[:steps, 1] * full,
        "fluid_heat_rate": fluid_rate[:steps, 1] * full,
        "heat_flux": heat_flux, "nusselt": nusselt, "volume": volume, "area": area,
    }


def energy_balance(series: dict, parameters: SphereChtParameters) -> dict:
    """Solid heat loss rho_p Cp_p V (T0 - T_avg(t)) against the time integral of the interface
    heat rate (backward Euler: each step's end-of-step rate times its step) as the fluid
    receives it; relative error at every step and its maximum over the run. ``solid_side_error``
    is the same with the solid's own surface flux (checks the post-processing: round-off only)."""
    time = np.concatenate([[0.0], series["time"]])
    capacity = parameters.particle_density * FLUID_HEAT_CAPACITY * series["volume"]
    loss = capacity * TEMPERATURE_SCALE * (1.0 - series["theta_mean"])
    transferred = np.cumsum(series["fluid_heat_rate"] * np.diff(time))
    solid_side = np.cumsum(series["heat_rate"] * np.diff(time))
    relative = (transferred - loss) / loss
    return {"solid_heat_loss": loss, "surface_heat_transferred": transferred,
            "relative_error": relative, "max_relative_error": float(np.max(np.abs(relative))),
            "final_relative_error": float(relative[-1]),
            "solid_side_error": float(np.max(np.abs((solid_side - loss) / loss)))}


def steady_nusselt(series: dict, window: tuple[float, float] | None = None) -> dict:
    """The late-time (quasi-steady) Nu of the cooling: mean of Nu(t) over the Fo window (default
    the last half of the run); drift = relative change over the window (how steady it is)."""
    fourier, nusselt = series["fourier"], series["nusselt"]
    if window is None:
        window = (0.5 * fourier[-1], fourier[-1])
    chosen = (fourier >= window[0]) & (fourier <= window[1])
    if chosen.sum() < 2:
        raise ValueError(f"fewer than two time steps in the Fo window {window}")
    values = nusselt[chosen]
    return {"nusselt": float(np.mean(values)), "final": float(values[-1]),
            "drift": float((values[-1] - values[0]) / np.mean(values)), "window": list(window)}


def one_d_mean_theta(fourier, biot: float) -> np.ndarray:
    """The 1-D model's volume-averaged theta at Fo for a constant Bi (exact Robin series,
    :func:`pyutils.analytical.sphere_cooling_mean_theta`)."""
    return sphere_cooling_mean_theta(np.asarray(fourier, float), float(biot))


def max_deviation(series: dict, biot: float, fourier_max: float = 1.0) -> dict:
    """Largest |theta_1D - theta_CFD| (in units of the initial difference theta0 = 1) for
    Fo <= fourier_max, the relative one |theta_1D - theta_CFD| / theta_CFD, and the Fo of each."""
    chosen = series["fourier"] <= fourier_max * (1 + 1e-9)
    fourier = series["fourier"][chosen]
    cfd = series["theta_mean"][chosen]
    model = one_d_mean_theta(fourier, biot)
    absolute = np.abs(model - cfd)
    relative = absolute / cfd
    return {"absolute": float(absolute.max()), "fourier_absolute": float(fourier[absolute.argmax()]),
            "relative": float(relative.max()), "fourier_relative": float(fourier[relative.argmax()]),
            "biot": float(biot)}


# ----- fields: VTK, surface profile, pictures (Fig. 3) ---------------------------------------
def export_vtk(case: str | os.PathLike, time: float) -> dict:
    """foamToVTK of T in both regions at the written time nearest ``time`` [s]; returns
    {region: (internal .vtu, {patch: .vtp})} and the time exported."""

    case = Path(case)
    times = sorted((float(entry.name), entry.name) for entry in case.iterdir()
                   if entry.is_dir() and re.fullmatch(r"[0-9.eE+-]+", entry.name)
                   and (entry / "solid" / "T").exists())
    if not times:
        raise ValueError(f"{case} has no written time with solid/T")
    value, name = min(times, key=lambda item: abs(item[0] - time))
    log = case / f"log.foamToVTK.{name}"
    with open(log, "w") as stream:
        status = subprocess.run(["foamToVTK", "-allRegions", "-time", name, "-fields", "(T)",
                                 "-name", f"VTK_{name}"], cwd=case, env=openfoam.environment(),
                                stdout=stream, stderr=subprocess.STDOUT).returncode
    if status != 0:
        raise openfoam.OpenFOAMError("foamToVTK", f"exited with status {status}", name, log)
    result = {"time": value}
    for region in ("fluid", "solid"):
        series = json.loads(next((case / f"VTK_{name}" / region).glob("*.vtm.series")).read_text())
        stem = Path(series["files"][-1]["name"]).with_suffix("")
        folder = case / f"VTK_{name}" / region / stem
        result[region] = (folder / "internal.vtu",
                          {path.stem: path for path in (folder / "boundary").glob("*.vtp")})
    return result


def _theta_cells(mesh):
    return (np.asarray(mesh.cell_data["T"]) - REFERENCE_TEMPERATURE) / TEMPERATURE_SCALE


def surface_profile(vtk: dict) -> dict:
    """theta on the sphere surface against the polar angle from the front stagnation point
    (0 degrees faces the oncoming flow, 180 the rear), and the solid's hottest point.

    hot_spot_axial is the axial position of the hottest solid cell over R: 0 for a spherically
    symmetric profile, > 0 when the maximum is shifted towards the rear stagnation point.
    """
    import pyvista as pv  # why: VTK 9.7; never beside Debian's LIGGGHTS (VTK 9.1)

    surface = pv.read(vtk["solid"][1]["solid_to_fluid"])
    centres = surface.cell_centers().points
    radial = np.hypot(centres[:, 1], centres[:, 2])
    angle = np.degrees(np.arctan2(radial, -centres[:, 0]))
    theta = _theta_cells(surface)
    order = np.argsort(angle)
    solid = pv.read(vtk["solid"][0])
    solid_theta = _theta_cells(solid)
    hottest = solid.cell_centers().points[np.argmax(solid_theta)]
    return {"angle": angle[order], "theta": theta[order],
            "front": float(theta[order][0]), "rear": float(theta[order][-1]),
            "hot_spot_axial": float(hottest[0] / (DIAMETER / 2)),
            "solid_max": float(solid_theta.max()), "solid_min": float(solid_theta.min())}
