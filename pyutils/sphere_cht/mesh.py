"""Sphere CHT, life stage 2: the mesh (blockMesh O-grid of the axisymmetric wedge and of the
3-D quarter domain; cell counts and gradings from the mesh level)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: parameters imports this module
    from pyutils.sphere_cht.parameters import SphereChtParameters


# ----- mesh ---------------------------------------------------------------------------------
def _graded_count(length: float, first: float, growth: float) -> tuple[int, float]:
    """Cells and blockMesh expansion ratio (last/first) for a geometric series of cells that
    starts at size ``first`` and grows by at most ``growth`` per cell over ``length``."""
    if length <= first:
        return 1, 1.0
    count = math.ceil(math.log(1.0 + length * (growth - 1.0) / first) / math.log(growth))
    # the ratio r that makes `count` cells starting at `first` fill `length` exactly
    return count, _fill_ratio(first, count, length, 1.0 + 1e-12, growth) ** (count - 1)


def _fill_ratio(first: float, count: int, length: float, low: float, high: float) -> float:
    """Cell-to-cell ratio r in [low, high] (bisection) with which ``count`` geometric cells,
    the first ``first`` long, fill ``length``: first (r^count - 1) / (r - 1) = length."""
    for _ in range(200):
        middle = 0.5 * (low + high)
        if first * (middle**count - 1.0) / (middle - 1.0) > length:
            high = middle
        else:
            low = middle
    return float(low)


def mesh_counts(parameters: SphereChtParameters) -> dict:
    """Cell counts and gradings of the O-grid, from the mesh level (refinement sqrt(2) per level)."""
    factor = math.sqrt(2.0) ** (parameters.mesh_level - 1)
    along_top = 2 * round(8 * factor)  # 90 degrees of the sphere (and the inner square's side)
    along_side = along_top // 2  # each 45 degrees at the front and the rear
    solid_radial = max(4, round(6 * factor))
    fluid_radial = round(18 * factor)
    # first fluid cell at the sphere: thin enough for the thermal boundary layer at Pe = Re Pr
    peclet = parameters.reynolds * parameters.prandtl
    wall_cell = min(0.01, 0.05 / math.sqrt(max(peclet, 1.0))) / factor
    ring = 0.5  # radial extent of the O-grid ring at the front/rear (box half width 1 - R 0.5)
    # expansion from the wall cell over `fluid_radial` cells spanning `ring`
    fluid_grading = _expansion(wall_cell, fluid_radial, ring)
    box_cell = 2.0 / along_top  # cell size along the box's edges
    growth = 1.0 + 0.12 / factor
    upstream = _graded_count(parameters.upstream_length - 1.0, box_cell, growth)
    downstream = _graded_count(parameters.downstream_length - 1.0, box_cell, growth)
    lateral = _graded_count(parameters.domain_radius - 1.0, box_cell, growth)
    return {
        "along_top": along_top, "along_side": along_side,
        "solid_radial": solid_radial, "solid_grading": 3.0,
        "fluid_radial": fluid_radial, "fluid_grading": fluid_grading, "wall_cell": wall_cell,
        "upstream": upstream, "downstream": downstream, "lateral": lateral,
    }


def blockmesh_entries(parameters: SphereChtParameters) -> dict:
    """vertices, blocks, edges and boundary of the wedge O-grid (in PyFoam's list form).

    Meridional plane (x along the flow, r >= 0); the sphere (radius 0.5) is a half disc meshed as
    an inner half square (half width 0.25) and three blocks to the arc; the fluid ring reaches a
    box of half width 1; five blocks extend it to the inlet, outlet and lateral wall. A point
    (x, r) becomes (x, r cos(phi/2), -+ r sin(phi/2)) on the back/front wedge planes; points on the
    axis are shared, giving collapsed (prism) cells there.
    """
    radius, core, box = 0.5, 0.25, 1.0
    upstream, downstream, lateral = (parameters.upstream_length, parameters.downstream_length,
                                     parameters.domain_radius)
    half = math.radians(parameters.wedge_angle) / 2.0
    cos_half, sin_half = math.cos(half), math.sin(half)
    diagonal = radius / math.sqrt(2.0)
    axis_points = {"A0": -upstream, "A1": -box, "A2": -radius, "A3": -core, "A4": core,
                   "A5": radius, "A6": box, "A7": downstream}
    plane_points = {
        "S1": (-core, core), "S2": (core, core), "P1": (-diagonal, diagonal), "P2": (diagonal, diagonal),
        "Q1": (-box, box), "Q2": (box, box), "T0": (-upstream, box), "T3": (downstream, box),
        "U0": (-upstream, lateral), "U1": (-box, lateral), "U2": (box, lateral), "U3": (downstream, lateral),
    }
    vertices, index = [], {}
    for name, x in axis_points.items():
        index[name, "b"] = index[name, "f"] = len(vertices)
        vertices.append([x, 0.0, 0.0])
    for side, sign in (("b", -1.0), ("f", 1.0)):
        for name, (x, r) in plane_points.items():
            index[name, side] = len(vertices)
            vertices.append([x, r * cos_half, sign * r * sin_half])

    def hexahedron(quad):
        return [index[name, "b"] for name in quad] + [index[name, "f"] for name in quad]

    counts = mesh_counts(parameters)
    top, side = counts["along_top"], counts["along_side"]
    solid_n, solid_g = counts["solid_radial"], counts["solid_grading"]
    fluid_n, fluid_g = counts["fluid_radial"], counts["fluid_grading"]
    (up_n, up_g), (down_n, down_g), (lat_n, lat_g) = (counts["upstream"], counts["downstream"],
                                                      counts["lateral"])
    # (quad counter-clockwise in the (x, r) plane, zone, cells, grading)
    block_list = [
        (("A3", "A4", "S2", "S1"), "solid", (top, side), (1, 1)),
        (("A2", "A3", "S1", "P1"), "solid", (solid_n, side), (solid_g, 1)),
        (("S1", "S2", "P2", "P1"), "solid", (top, solid_n), (1, 1 / solid_g)),
        (("A4", "A5", "P2", "S2"), "solid", (solid_n, side), (1 / solid_g, 1)),
        (("A1", "A2", "P1", "Q1"), "fluid", (fluid_n, side), (1 / fluid_g, 1)),
        (("P1", "P2", "Q2", "Q1"), "fluid", (top, fluid_n), (1, fluid_g)),
        (("A5", "A6", "Q2", "P2"), "fluid", (fluid_n, side), (fluid_g, 1)),
        (("A0", "A1", "Q1", "T0"), "fluid", (up_n, side), (1 / up_g, 1)),
        (("A6", "A7", "T3", "Q2"), "fluid", (down_n, side), (down_g, 1)),
        (("Q1", "Q2", "U2", "U1"), "fluid", (top, lat_n), (1, lat_g)),
        (("T0", "Q1", "U1", "U0"), "fluid", (up_n, lat_n), (1 / up_g, lat_g)),
        (("Q2", "T3", "U3", "U2"), "fluid", (down_n, lat_n), (down_g, lat_g)),
    ]
    blocks = [f"hex {_tokens(hexahedron(quad))} {zone} {_tokens([n1, n2, 1])} "
              f"simpleGrading {_tokens([g1, g2, 1])}"
              for quad, zone, (n1, n2), (g1, g2) in block_list]

    edges = []
    for start, end, angle in (("A2", "P1", 157.5), ("P1", "P2", 90.0), ("P2", "A5", 22.5)):
        x, r = radius * math.cos(math.radians(angle)), radius * math.sin(math.radians(angle))
        for side_name, sign in (("b", -1.0), ("f", 1.0)):
            edges.append(f"arc {index[start, side_name]} {index[end, side_name]} "
                         f"{_tokens([x, r * cos_half, sign * r * sin_half])}")

    def face(first, second):
        """The quad face of the segment first-second (meridional edge) spanning the wedge."""
        return _tokens([index[first, "b"], index[second, "b"], index[second, "f"], index[first, "f"]])

    def plane(quad, side_name):
        faces = [index[name, side_name] for name in quad]
        return _tokens(faces if side_name == "f" else faces[::-1])

    wedge_faces = {side_name: [plane(quad, side_name) for quad, *_ in block_list]
                   for side_name in ("b", "f")}
    boundary = [
        "inlet", {"type": "patch", "faces": [face("A0", "T0"), face("T0", "U0")]},
        "outlet", {"type": "patch", "faces": [face("A7", "T3"), face("T3", "U3")]},
        "lateral", {"type": "patch", "faces": [face("U0", "U1"), face("U1", "U2"), face("U2", "U3")]},
        "front", {"type": "wedge", "faces": wedge_faces["f"]},
        "back", {"type": "wedge", "faces": wedge_faces["b"]},
        "axis", {"type": "empty", "faces": [face(a, b) for a, b in (
            ("A0", "A1"), ("A1", "A2"), ("A2", "A3"), ("A3", "A4"), ("A4", "A5"), ("A5", "A6"),
            ("A6", "A7"))]},
    ]
    return {"vertices": [_tokens(point) for point in vertices], "blocks": blocks, "edges": edges,
            "boundary": boundary}


def _expansion(first: float, count: int, length: float) -> float:
    """blockMesh expansion ratio (last/first) of ``count`` geometric cells filling ``length``
    with the first one ``first`` long (1 when uniform cells are already finer)."""
    if count < 2 or first * count >= length:
        return 1.0
    return float(_fill_ratio(first, count, length, 1.0, 10.0) ** (count - 1))


#: half width of the solid's inner cube in the 3-D O-grid (sphere radius 0.5)
CORE_3D = 0.2


def blockmesh_entries_3d(parameters: SphereChtParameters) -> dict:
    """vertices, blocks, edges, faces, geometry and boundary of the 3-D quarter domain.

    x along the flow, y >= 0, z >= 0 with symmetry planes y = 0 and z = 0 (the flow and the
    temperature field are symmetric about both, since they are axisymmetric up to Re ~ 210).
    Solid: an inner cube of half width :data:`CORE_3D` and four shell blocks to the sphere;
    fluid: four shell blocks from the sphere to a cube of half width 1, then an upstream and a
    downstream block and two ring blocks in each of three axial segments out to a lateral
    cylinder (slip wall) of radius ``domain_radius``. The block faces on the sphere are projected
    onto it (blockMesh ``project``). Cell counts follow :func:`mesh_counts`: the sphere carries
    along_side cells per half cube face in both directions (the wedge's meridional spacing, and
    the same spacing around the axis), the first fluid cell is ``wall_cell`` thick on every
    radial edge, and the far field grows as in the wedge.
    """
    radius, core, box = 0.5, CORE_3D, 1.0
    upstream, downstream, lateral = (parameters.upstream_length, parameters.downstream_length,
                                     parameters.domain_radius)
    counts = mesh_counts(parameters)
    half = counts["along_side"]
    solid_n, solid_g = counts["solid_radial"], counts["solid_grading"]
    fluid_n, wall = counts["fluid_radial"], counts["wall_cell"]
    (up_n, up_g), (down_n, down_g), (lat_n, lat_g) = (counts["upstream"], counts["downstream"],
                                                      counts["lateral"])
    points: dict[str, tuple] = {}
    for sx, xs in (("m", -1.0), ("p", 1.0)):
        for sy in (0, 1):
            for sz in (0, 1):
                key = f"{sx}{sy}{sz}"
                direction = np.array([xs, sy, sz], float)
                points["c" + key] = tuple(core * direction)
                points["s" + key] = tuple(radius * direction / np.linalg.norm(direction))
                points["b" + key] = tuple(box * direction)
    axial = (-upstream, -box, box, downstream)
    for sy in (0, 1):
        for sz in (0, 1):
            points[f"u{sy}{sz}"] = (-upstream, box * sy, box * sz)
            points[f"d{sy}{sz}"] = (downstream, box * sy, box * sz)
    for index, x in enumerate(axial):
        for k, angle in enumerate((0.0, 45.0, 90.0)):
            a = math.radians(angle)
            points[f"r{index}{k}"] = (x, lateral * math.cos(a), lateral * math.sin(a))
    names = list(points)
    number = {name: i for i, name in enumerate(names)}

    def square(index, sy, sz):
        return (f"u{sy}{sz}", f"bm{sy}{sz}", f"bp{sy}{sz}", f"d{sy}{sz}")[index]

    blocks, zones = [], []

    def add(corner, cells, grading, zone):
        """corner(i, j, k) -> vertex name; grading(direction, a, b) -> expansion of the edge
        of that direction at the other two logical coordinates (a, b) in axis order."""
        c = {(i, j, k): np.array(points[corner(i, j, k)]) for i in (0, 1) for j in (0, 1)
             for k in (0, 1)}
        jacobian = np.dot(np.cross(c[1, 0, 0] - c[0, 0, 0], c[0, 1, 0] - c[0, 0, 0]),
                          c[0, 0, 1] - c[0, 0, 0])
        if jacobian < 0:  # left-handed: mirror the first logical direction
            corner0, grading0 = corner, grading
            corner = lambda i, j, k: corner0(1 - i, j, k)  # noqa: E731

            def grading(direction, a, b):
                if direction == 0:
                    return 1.0 / grading0(0, a, b)
                return grading0(direction, 1 - a, b)
        order = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1),
                 (0, 1, 1)]
        edges = ([grading(0, j, k) for j, k in ((0, 0), (1, 0), (1, 1), (0, 1))]
                 + [grading(1, i, k) for i, k in ((0, 0), (1, 0), (1, 1), (0, 1))]
                 + [grading(2, i, j) for i, j in ((0, 0), (1, 0), (1, 1), (0, 1))])
        blocks.append(f"hex {_tokens([number[corner(*o)] for o in order])} {zone} "
                      f"{_tokens(list(cells))} edgeGrading {_tokens([float(e) for e in edges])}")
        zones.append([corner(*o) for o in order])

    # solid: core cube
    add(lambda i, j, k: f"c{'mp'[i]}{j}{k}", (2 * half, half, half),
        lambda d, a, b: 1.0, "solid")
    # cube faces that are not on a symmetry plane: face -> (corner of face coordinates (a, b),
    # cells along a, cells along b)
    faces = {
        "xm": (lambda a, b: f"m{a}{b}", half, half),
        "xp": (lambda a, b: f"p{a}{b}", half, half),
        "y1": (lambda a, b: f"{'mp'[a]}1{b}", 2 * half, half),
        "z1": (lambda a, b: f"{'mp'[a]}{b}1", 2 * half, half),
    }
    for name, (key, n_a, n_b) in faces.items():
        # solid shell: k from the cube (0) to the sphere (1), cells finer at the sphere
        add(lambda i, j, k, key=key: ("c", "s")[k] + key(i, j), (n_a, n_b, solid_n),
            lambda d, a, b: 1.0 / solid_g if d == 2 else 1.0, "solid")

        # fluid shell: k from the sphere (0) to the box (1), first cell `wall` on every edge
        def fluid_grading(d, a, b, key=key):
            if d != 2:
                return 1.0
            length = np.linalg.norm(np.subtract(points["b" + key(a, b)], points["s" + key(a, b)]))
            return _expansion(wall, fluid_n, float(length))
        add(lambda i, j, k, key=key: ("s", "b")[k] + key(i, j), (n_a, n_b, fluid_n),
            fluid_grading, "fluid")
    # far field: i axial segment; upstream and downstream cores
    add(lambda i, j, k: square(i, j, k), (up_n, half, half),
        lambda d, a, b: 1.0 / up_g if d == 0 else 1.0, "fluid")
    add(lambda i, j, k: square(2 + i, j, k), (down_n, half, half),
        lambda d, a, b: down_g if d == 0 else 1.0, "fluid")
    # rings: j along the square's side, k from the square (0) to the cylinder (1)
    segments = ((0, up_n, 1.0 / up_g), (1, 2 * half, 1.0), (2, down_n, down_g))
    sides = (((1, 0), (1, 1), 0, 1), ((1, 1), (0, 1), 1, 2))
    for segment, n_x, g_x in segments:
        for first, second, arc0, arc1 in sides:
            def corner(i, j, k, segment=segment, first=first, second=second, arc0=arc0,
                       arc1=arc1):
                if k == 0:
                    sy, sz = (first, second)[j]
                    return square(segment + i, sy, sz)
                return f"r{segment + i}{(arc0, arc1)[j]}"
            add(corner, (n_x, half, lat_n),
                lambda d, a, b, g_x=g_x: g_x if d == 0 else (lat_g if d == 2 else 1.0), "fluid")

    # curved edges: great-circle arcs on the sphere, circular arcs on the lateral cylinder
    edges, seen = [], set()

    def arc(first, second, middle):
        pair = frozenset((first, second))
        if pair not in seen:
            seen.add(pair)
            edges.append(f"arc {number[first]} {number[second]} {_tokens([float(v) for v in middle])}")
    order = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1),
             (0, 1, 1)]
    block_edges = ((0, 1), (3, 2), (7, 6), (4, 5), (0, 3), (1, 2), (5, 6), (4, 7), (0, 4), (1, 5),
                   (2, 6), (3, 7))
    for corners in zones:
        for first, second in ((corners[a], corners[b]) for a, b in block_edges):
            if first[0] == second[0] == "s":
                middle = 0.5 * (np.array(points[first]) + np.array(points[second]))
                arc(first, second, radius * middle / np.linalg.norm(middle))
            elif first[0] == second[0] == "r" and first[1] == second[1]:
                start_point, end_point = np.array(points[first]), np.array(points[second])
                middle = 0.5 * (start_point + end_point)
                scale = lateral / math.hypot(middle[1], middle[2])
                arc(first, second, (middle[0], middle[1] * scale, middle[2] * scale))

    # the block faces on the sphere, projected onto it; boundary faces found by position
    face_order = {0: [(0, 0, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1)],
                  1: [(1, 0, 0), (1, 0, 1), (1, 1, 1), (1, 1, 0)],
                  2: [(0, 0, 0), (0, 0, 1), (1, 0, 1), (1, 0, 0)],
                  3: [(0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1)],
                  4: [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)],
                  5: [(0, 0, 1), (0, 1, 1), (1, 1, 1), (1, 0, 1)]}
    used: dict[frozenset, list] = {}
    for corners in zones:
        lookup = dict(zip(order, corners))
        for quad in face_order.values():
            face = [lookup[o] for o in quad]
            used.setdefault(frozenset(face), []).append(face)
    patches = {"inlet": [], "outlet": [], "lateral": [], "symmetry_y0": [], "symmetry_z0": []}
    projected = []
    for key, faces_found in used.items():
        face = faces_found[0]
        coordinates = np.array([points[name] for name in face])
        if all(name.startswith("s") for name in face):
            if frozenset(face) not in {frozenset(p) for p in projected}:
                projected.append(face)
            continue
        if len(faces_found) > 1:
            continue
        radial = np.hypot(coordinates[:, 1], coordinates[:, 2])
        if np.allclose(coordinates[:, 0], -upstream):
            patches["inlet"].append(face)
        elif np.allclose(coordinates[:, 0], downstream):
            patches["outlet"].append(face)
        elif np.allclose(coordinates[:, 1], 0.0):
            patches["symmetry_y0"].append(face)
        elif np.allclose(coordinates[:, 2], 0.0):
            patches["symmetry_z0"].append(face)
        elif np.allclose(radial, lateral):
            patches["lateral"].append(face)
        else:
            raise AssertionError(f"unclassified boundary face {face}")
    kinds = {"inlet": "patch", "outlet": "patch", "lateral": "patch",
             "symmetry_y0": "symmetryPlane", "symmetry_z0": "symmetryPlane"}
    boundary = []
    for name, found in patches.items():
        boundary += [name, {"type": kinds[name],
                            "faces": [_tokens([number[v] for v in face]) for face in found]}]
    return {"vertices": [_tokens([float(v) for v in points[name]]) for name in names],
            "blocks": blocks, "edges": edges, "boundary": boundary,
            "faces": [f"project {_tokens([number[v] for v in face])} sphere"
                      for face in projected],
            "geometry": {"sphere": {"type": "searchableSphere", "centre": "(0 0 0)",
                                    "radius": radius}}}


def _tokens(values) -> str:
    """An OpenFOAM list ``(a b c)`` with full precision (PyFoam would round to 6 digits and
    prefix long heterogeneous lists with a count that blockMesh misreads)."""
    return "(" + " ".join(f"{value:.12g}" if isinstance(value, float) else str(value)
                          for value in values) + ")"
