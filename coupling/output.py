"""Data out of a coupled bed: VTK particles for ParaView and the snapshot for pictures.

:func:`write_particles_vtk` writes a VTK unstructured grid (``.vtu``, via meshio) with one
vertex per particle and the point data ParaView needs to draw spheres (Glyph by ``radius``)
coloured by any of the temperatures: ``surface_temperature``, ``centre_temperature``,
``mean_temperature`` [K], plus ``id``, ``type`` (1 bed, 2/3 walls), ``velocity`` [m s-1].
:func:`save_snapshot` keeps positions, radii and the radial profiles of a snapshot in an
``.npz`` file, which :mod:`stages.render` draws in a separate process (Debian's LIGGGHTS and
pyvista link different VTK versions).
"""
from __future__ import annotations

import os
from pathlib import Path

import meshio
import numpy as np

from coupling.bed import CoupledSnapshot
from pyutils.io import write_atomic as _atomic


def write_particles_vtk(snapshot: CoupledSnapshot, path: str | os.PathLike) -> Path:
    """Particles of ``snapshot`` as a ``.vtu`` file (atomic)."""
    count = len(snapshot.ids)
    mesh = meshio.Mesh(
        np.asarray(snapshot.positions, float),
        [("vertex", np.arange(count).reshape(-1, 1))],
        point_data={"id": np.asarray(snapshot.ids, np.int64),
                    "type": np.asarray(snapshot.types, np.int64),
                    "radius": np.asarray(snapshot.radii, float),
                    "velocity": np.asarray(snapshot.velocities, float),
                    "surface_temperature": snapshot.surface_temperature,
                    "centre_temperature": snapshot.centre_temperature,
                    "mean_temperature": snapshot.mean_temperature})
    return _atomic(Path(path), lambda name: meshio.write(name, mesh, file_format="vtu"))


def save_snapshot(snapshot: CoupledSnapshot, path: str | os.PathLike, **metadata) -> Path:
    """Positions, radii, types, temperatures and radial profiles as ``.npz`` (atomic);
    ``metadata`` (numbers or strings, e.g. box lengths and a title) is stored alongside."""
    rows = np.asarray(snapshot.profile_ids) - 1
    arrays = {"positions": snapshot.positions, "radii": snapshot.radii, "types": snapshot.types,
              "surface_temperature": snapshot.surface_temperature,
              "mean_temperature": snapshot.mean_temperature,
              "centre_temperature": snapshot.centre_temperature,
              "profile_rows": rows, "profiles": snapshot.profiles,
              "node_radius": snapshot.node_radius}
    arrays.update({f"meta_{key}": np.asarray(value) for key, value in metadata.items()})

    def write(name):
        with open(name, "wb") as stream:
            np.savez_compressed(stream, **arrays)

    return _atomic(Path(path), write)
