"""Fig. 8-like pictures of a coupled bed (pyvista, off screen), run in a child process.

The bed is drawn as spheres coloured by their surface temperature; a cut-away removes the
front part (z > z_cut) and shows, on the cut face of every particle the plane crosses, the
particle's radial temperature profile T(r) (from parscale) interpolated to each point of the
section: intra-particle gradients appear as rings (Forgber et al. 2017, Fig. 8).

Debian's LIGGGHTS and pyvista link different VTK libraries, so :func:`render_in_child` runs
this module as ``python -m stages.render SNAPSHOT.npz OUT.png`` in its own process.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from pyutils.cli import main_wrapper


def _section_profile(node_radius, profile, radius_fraction):
    return np.interp(radius_fraction, node_radius, profile)


def render_bed(snapshot_path: str | os.PathLike, image_path: str | os.PathLike, *,
               title: str = "", temperature_range: tuple[float, float] | None = None,
               cut_fraction: float = 0.5, window=(900, 900)) -> Path:
    """Draw the snapshot into ``image_path`` (PNG, written atomically)."""
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv  # why: VTK 9.7; never beside Debian's LIGGGHTS (VTK 9.1)

    data = np.load(snapshot_path)
    positions, radii = data["positions"], data["radii"]
    surface = data["surface_temperature"]
    box = data["meta_box_lengths"] if "meta_box_lengths" in data else positions.max(axis=0)
    low, high = temperature_range or (float(surface.min()), float(surface.max()))
    z_cut = cut_fraction * float(box[2])
    pv.OFF_SCREEN = True
    plotter = pv.Plotter(off_screen=True, window_size=list(window))
    behind = positions[:, 2] - radii < z_cut
    cloud = pv.PolyData(positions[behind])
    cloud["surface_temperature"] = surface[behind]
    cloud["scale"] = 2.0 * radii[behind]
    spheres = cloud.glyph(scale="scale", geom=pv.Sphere(radius=0.5, theta_resolution=18,
                                                         phi_resolution=12), orient=False)
    spheres = spheres.clip(normal=(0, 0, 1), origin=(0, 0, z_cut), invert=True)
    scalar_bar = {"title": "T [K]", "vertical": True}
    plotter.add_mesh(spheres, scalars="surface_temperature", cmap="coolwarm",
                     clim=(low, high), scalar_bar_args=scalar_bar)
    # cut faces: the radial profile of each particle the plane crosses
    rows = {int(r): k for k, r in enumerate(data["profile_rows"])}
    profiles, node_radius = data["profiles"], data["node_radius"]
    discs = []
    for index in np.flatnonzero(np.abs(positions[:, 2] - z_cut) < radii):
        offset = z_cut - positions[index, 2]
        section = float(np.sqrt(radii[index] ** 2 - offset ** 2))
        if section < 0.05 * radii[index]:
            continue
        disc = pv.Disc(center=(positions[index, 0], positions[index, 1], z_cut), inner=0.0,
                       outer=section, normal=(0, 0, 1), r_res=8, c_res=24)
        distance = np.sqrt(np.sum((disc.points - positions[index]) ** 2, axis=1))
        fraction = np.clip(distance / radii[index], 0.0, 1.0)
        if index in rows:
            values = _section_profile(node_radius, profiles[:, rows[index]], fraction)
        else:
            values = np.full(disc.n_points, surface[index])
        disc["surface_temperature"] = values
        discs.append(disc)
    if discs:
        plotter.add_mesh(pv.merge(discs), scalars="surface_temperature", cmap="coolwarm",
                         clim=(low, high), show_scalar_bar=False, lighting=False)
    plotter.add_text(title, font_size=12)
    # oblique view onto the cut face (z = z_cut) from the front right, slightly above
    focus = (0.5 * box[0], 0.5 * box[1], 0.5 * z_cut)
    plotter.camera_position = [(focus[0] + 0.9 * box[1], focus[1] + 0.35 * box[1],
                                z_cut + 1.9 * box[1]), focus, (0, 1, 0)]
    image_path = Path(image_path)
    image_path.parent.mkdir(parents=True, exist_ok=True)
    temporary = image_path.with_name(f".{image_path.stem}.tmp.png")
    plotter.screenshot(str(temporary))
    plotter.close()
    os.replace(temporary, image_path)
    return image_path


def render_in_child(snapshot_path, image_path, *, title: str = "",
                    temperature_range=None, timeout: float = 300.0) -> Path:
    """:func:`render_bed` in a separate Python process (raises RuntimeError with its output)."""
    command = [sys.executable, "-m", "stages.render", str(snapshot_path), str(image_path),
               "--title", title]
    if temperature_range is not None:
        command += ["--range", repr(float(temperature_range[0])),
                    repr(float(temperature_range[1]))]
    root = Path(__file__).resolve().parent.parent
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(filter(None, [str(root),
                                                              environment.get("PYTHONPATH")]))
    environment.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                          env=environment)
    if done.returncode != 0 or not Path(image_path).exists():
        raise RuntimeError(f"rendering {image_path} failed (status {done.returncode}): "
                           f"{(done.stdout + done.stderr)[-2000:]}")
    return Path(image_path)


@main_wrapper("python -m coupling.render")
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coupling.render", allow_abbrev=False,
                                     description=__doc__.splitlines()[0])
    parser.add_argument("snapshot")
    parser.add_argument("image")
    parser.add_argument("--title", default="")
    parser.add_argument("--range", nargs=2, type=float, default=None)
    args = parser.parse_args(argv)
    if not Path(args.snapshot).is_file():
        raise ValueError(f"snapshot {args.snapshot}: no such file")
    render_bed(args.snapshot, args.image, title=args.title,
               temperature_range=tuple(args.range) if args.range else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
