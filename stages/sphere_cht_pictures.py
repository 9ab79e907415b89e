"""Fig. 3-like pictures of a sphere CHT case (pyvista, off screen): the meridional section of
both regions coloured by theta, from :func:`pyutils.sphere_cht.export_vtk`. Moved out of
:mod:`pyutils.sphere_cht.post` (issue 11: library code never draws), code unchanged.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pyutils.sphere_cht.post import _theta_cells


def _meridional(path) -> "pyvista.PolyData":
    """The wedge cut by its mid-plane z = 0, mirrored about the axis: a full (x, r) section,
    with point data theta, rotated so that the flow runs vertically downwards."""
    import pyvista as pv  # why: VTK 9.7; never beside Debian's LIGGGHTS (VTK 9.1)

    mesh = pv.read(path)
    mesh.cell_data["theta"] = _theta_cells(mesh)
    section = mesh.slice(normal=(0, 0, 1), origin=(0, 0, 0)).cell_data_to_point_data()
    mirrored = section.copy()
    mirrored.points[:, 1] *= -1.0
    both = section.merge(mirrored)
    # display: horizontal = r, vertical = -x (flow from top to bottom, as in Fig. 3)
    points = both.points.copy()
    both.points = np.column_stack([points[:, 1], -points[:, 0], np.zeros(len(points))])
    return both


def render_temperature(vtk: dict, path: str | os.PathLike, title: str, extent: float = 2.5,
                       levels: int = 12) -> Path:
    """A Fig. 3-like picture: theta in the fluid and the particle (one colour scale), white
    iso-contours in the fluid, flow vertically downwards; off-screen pyvista to PNG."""
    return _render(vtk, Path(path), title, extent, levels)


def _render(vtk: dict, path: Path, title: str, extent: float, levels: int) -> Path:
    import pyvista as pv  # why: VTK 9.7; never beside Debian's LIGGGHTS (VTK 9.1)

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    fluid = _meridional(vtk["fluid"][0])
    solid = _meridional(vtk["solid"][0])
    box = (-extent, extent, -extent, extent, -1, 1)
    fluid = fluid.clip_box(box, invert=False)
    high = max(float(solid.point_data["theta"].max()), 1e-6)
    plotter = pv.Plotter(off_screen=True, window_size=(800, 860))
    common = dict(scalars="theta", cmap="jet", clim=(0.0, high))
    plotter.add_mesh(solid, show_scalar_bar=False, **common)
    plotter.add_mesh(fluid, scalar_bar_args=dict(title="theta", n_labels=6, vertical=True,
                                                 position_x=0.86, position_y=0.1, height=0.8),
                     **common)
    contours = fluid.contour(isosurfaces=np.linspace(0.0, high, levels + 2)[1:-1], scalars="theta")
    if contours.n_points:
        contours.clear_data()
        plotter.add_mesh(contours, color="white", line_width=2, show_scalar_bar=False)
    plotter.add_text(title, font_size=11, position="upper_left")
    plotter.view_xy()
    plotter.camera.zoom(1.0)
    temporary = path.with_name(f".{path.stem}.tmp.png")
    path.parent.mkdir(parents=True, exist_ok=True)
    plotter.screenshot(str(temporary))
    plotter.close()
    os.replace(temporary, path)
    return path
