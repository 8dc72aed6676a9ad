"""The deformable bodies as MuJoCo flexes: a square cloth sheet (2D) and a flat plush toy (3D, tetrahedra).

Both are built point by point (``flexcomp type="direct"``), so vertex ``i`` of the flex is point
``i`` here, with texture coordinates that map the body's footprint onto a photograph. They are
returned in their rest shape, lying on the table (z up) and centred on the origin.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import permutations

import numpy as np
from scipy import ndimage

from .scene import floats


@dataclass(frozen=True)
class FlexMaterial:
    """Physical parameters of a flex (SI units).

    Attributes:
        young: Young's modulus (Pa) of the continuum elasticity.
        poisson: Poisson's ratio.
        damping: Rayleigh damping of the elasticity (s).
        thickness: shell thickness for the bending energy of a 2D flex (m); unused in 3D.
        edge_equality: hard edge-length constraints (inextensible cloth).
        friction: sliding friction against the table and itself.
        selfcollide: MuJoCo's self-collision mode ("none", "auto", ...).
        solref: contact solver reference (time constant, damping ratio).
    """

    young: float = 5e4
    poisson: float = 0.0
    damping: float = 0.001
    thickness: float = 0.001
    edge_equality: bool = True
    friction: float = 0.8
    selfcollide: str = "auto"
    solref: tuple[float, float] = (0.02, 1.0)


@dataclass(frozen=True, eq=False)
class FlexBody:
    """A flex body in its rest shape.

    Attributes:
        name: flex name (vertex bodies are ``<name>_<i>``).
        dim: 2 (triangles) or 3 (tetrahedra).
        points: ``[N, 3]`` rest positions, lying on the table, centred on the origin.
        elements: ``[E, dim + 1]`` vertex indices.
        texcoord: ``[N, 2]`` texture coordinates in [0, 1] (u right, v down in the photo).
        faces: ``[F, 3]`` surface triangles (rendered surface, grasping, Chamfer, oracle flow).
        mass: total mass (kg).
        radius: collision radius around the elements (half the cloth's thickness).
        material: physical parameters.
    """

    name: str
    dim: int
    points: np.ndarray
    elements: np.ndarray
    texcoord: np.ndarray
    faces: np.ndarray
    mass: float
    radius: float
    material: FlexMaterial

    @property
    def surface(self) -> np.ndarray:
        """``[S]`` indices of the vertices on the surface mesh (the graspable ones)."""
        return np.unique(self.faces)

    def xml(self, material: str) -> str:
        """The ``<flexcomp>`` element (vertex bodies under the world body), showing ``material``."""
        m = self.material
        elastic = f'elastic2d="bend" thickness="{m.thickness}"' if self.dim == 2 else ""
        edge = '<edge equality="true" solref="0.02 1" solimp="0.99 0.999 0.001"/>' if m.edge_equality else ""
        return f"""<flexcomp name="{self.name}" type="direct" dim="{self.dim}" radius="{self.radius}" mass="{self.mass}"
      material="{material}" point="{floats(self.points, 8)}" element="{' '.join(map(str, self.elements.ravel()))}"
      texcoord="{floats(self.texcoord, 6)}">
      <contact condim="3" friction="{m.friction}" selfcollide="{m.selfcollide}" solref="{m.solref[0]} {m.solref[1]}"/>
      {edge}
      <elasticity young="{m.young}" poisson="{m.poisson}" damping="{m.damping}" {elastic}/>
    </flexcomp>"""


def _grid_faces(index: np.ndarray) -> np.ndarray:
    """Triangles over the full cells of the lattice ``index`` [H, W] (-1 = absent) -> [F, 3], counter-clockwise from +z."""
    a, b = index[:-1, :-1], index[:-1, 1:]  # (row, col), (row, col+1)
    c, d = index[1:, :-1], index[1:, 1:]  # (row+1, col), (row+1, col+1)
    full = (a >= 0) & (b >= 0) & (c >= 0) & (d >= 0)
    return np.concatenate([np.stack([a[full], c[full], b[full]], 1), np.stack([b[full], c[full], d[full]], 1)])


def cloth_sheet(n: int = 20, side: float = 0.2, mass: float = 0.08, radius: float = 0.002,
                material: FlexMaterial = FlexMaterial()) -> FlexBody:
    """A square ``side`` x ``side`` cloth of ``n`` x ``n`` vertices lying flat on the table.

    Row r, column c is vertex ``r * n + c`` at ``x = (c / (n-1) - 0.5) * side``,
    ``y = (0.5 - r / (n-1)) * side``, ``z = radius``; its texture coordinate is ``(c, r) / (n - 1)``.
    """
    if n < 2 or side <= 0 or mass <= 0:
        raise ValueError(f"cloth_sheet needs n >= 2, side > 0, mass > 0; got n={n}, side={side}, mass={mass}")
    r, c = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    u, v = c.ravel() / (n - 1), r.ravel() / (n - 1)
    points = np.stack([(u - 0.5) * side, (0.5 - v) * side, np.full(n * n, radius)], 1)  # [N, 3]
    faces = _grid_faces(np.arange(n * n).reshape(n, n))
    return FlexBody("cloth", 2, points, faces, np.stack([u, v], 1), faces, float(mass), float(radius), material)


def plush_silhouette(res: int, extent: float, scale: float = 1.0) -> np.ndarray:
    """Boolean [res, res] footprint of a sloth-like plush (body, head, two arms, two legs).

    Row r / column c covers the point ``x = (c / (res-1) - 0.5) * extent``,
    ``y = (0.5 - r / (res-1)) * extent`` (metres, y forward). ``scale`` enlarges the toy (1 = about
    0.23 m across the arms).
    """
    t = np.linspace(-0.5, 0.5, res) * extent / scale
    x, y = np.meshgrid(t, -t)

    def capsule(ax: float, ay: float, bx: float, by: float, rad: float) -> np.ndarray:
        dx, dy = bx - ax, by - ay
        s = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0, 1)
        return (x - ax - s * dx) ** 2 + (y - ay - s * dy) ** 2 <= rad * rad

    body = (x / 0.055) ** 2 + (y / 0.045) ** 2 <= 1.0
    head = x**2 + (y - 0.065) ** 2 <= 0.035**2
    limbs = [capsule(sx * 0.03, 0.02, sx * 0.115, 0.07, 0.017) for sx in (-1, 1)]  # arms
    limbs += [capsule(sx * 0.03, -0.025, sx * 0.09, -0.095, 0.019) for sx in (-1, 1)]  # legs
    return body | head | limbs[0] | limbs[1] | limbs[2] | limbs[3]


def _kuhn_tets(corners: np.ndarray) -> np.ndarray:
    """Six tetrahedra per hexahedral cell (Kuhn's subdivision, conforming across neighbours).

    Args:
        corners: ``[K, 2, 2, 2]`` vertex indices of K cells, axes (row, col, layer).

    Returns:
        ``[6K, 4]`` tetrahedra.
    """
    tets = []
    for order in permutations(range(3)):
        path = [np.zeros(3, int)]
        for axis in order:
            nxt = path[-1].copy()
            nxt[axis] = 1
            path.append(nxt)
        tets.append(np.stack([corners[:, p[0], p[1], p[2]] for p in path], 1))
    return np.concatenate(tets)


def _boundary_faces(tets: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Triangles used by exactly one tetrahedron, oriented outwards -> [F, 3]."""
    tri = np.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 3, 2]], tets[:, [0, 1, 3]], tets[:, [0, 2, 1]]])
    opposite = np.concatenate([tets[:, 0], tets[:, 1], tets[:, 2], tets[:, 3]])
    _, inv, counts = np.unique(np.sort(tri, 1), axis=0, return_inverse=True, return_counts=True)
    keep = counts[inv.ravel()] == 1
    tri, opposite = tri[keep], opposite[keep]
    p = points[tri]  # [F, 3, 3]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    inward = (normal * (points[opposite] - p[:, 0])).sum(1) > 0
    tri[inward] = tri[inward][:, [0, 2, 1]]
    return tri


def plush(spacing: float = 0.012, scale: float = 1.1, max_height: float = 0.035, mass: float = 0.3, radius: float = 0.002,
          material: FlexMaterial = FlexMaterial(young=3e3, poisson=0.3, damping=0.005, edge_equality=False,
                                                selfcollide="none")) -> FlexBody:
    """A flat, stuffed plush toy: a volumetric flex of two vertex layers over the silhouette, puffier where it is wide.

    The bottom layer rests on the table; the top layer sits at a height that grows with the distance
    to the silhouette's outline (thin limbs, a thick belly). Every lattice cell with four corners
    becomes a hexahedron split into six tetrahedra.

    Args:
        spacing: lattice spacing in metres.
        scale: size of the toy relative to :func:`plush_silhouette`'s default.
        max_height: thickness of the widest part (metres).
        mass: total mass in kg.
        radius: collision radius of the flex.
        material: elasticity (Saint Venant-Kirchhoff) and contact parameters.

    Returns:
        A :class:`FlexBody` of dim 3; the first half of the vertices is the top layer.
    """
    extent = 0.30 * scale
    res = int(round(extent / spacing)) + 1
    mask = ndimage.binary_opening(plush_silhouette(res, extent, scale), iterations=1)
    cells = mask[:-1, :-1] & mask[:-1, 1:] & mask[1:, :-1] & mask[1:, 1:]
    used = np.zeros_like(mask)
    for dr in (0, 1):
        for dc in (0, 1):
            used[dr:res - 1 + dr, dc:res - 1 + dc] |= cells
    index = -np.ones(mask.shape, np.int64)
    m = int(used.sum())
    index[used] = np.arange(m)
    rows, cols = np.nonzero(used)
    px = (cols / (res - 1) - 0.5) * extent
    py = (0.5 - rows / (res - 1)) * extent
    dist = ndimage.distance_transform_edt(np.pad(used, 1))[1:-1, 1:-1][used] * spacing  # metres to the outline
    height = radius + np.minimum(max_height, 0.25 * max_height + 0.9 * dist)
    points = np.concatenate([np.stack([px, py, height], 1), np.stack([px, py, np.full(m, radius)], 1)])  # [2M, 3]
    r, c = np.nonzero(cells)
    quad = np.stack([np.stack([index[r, c], index[r, c + 1]], 1), np.stack([index[r + 1, c], index[r + 1, c + 1]], 1)], 1)
    corners = np.stack([quad + m, quad], -1)  # [K, 2, 2, 2] (row, col, layer: bottom, top)
    tets = _kuhn_tets(corners)
    vol = np.einsum("kd,kd->k", np.cross(points[tets[:, 1]] - points[tets[:, 0]], points[tets[:, 2]] - points[tets[:, 0]]),
                    points[tets[:, 3]] - points[tets[:, 0]])
    tets[vol < 0] = tets[vol < 0][:, [0, 2, 1, 3]]  # positive volumes
    uv = np.tile(np.stack([px / extent + 0.5, 0.5 - py / extent], 1), (2, 1))
    return FlexBody("plush", 3, points, tets, uv, _boundary_faces(tets, points), float(mass), float(radius), material)


def placed(body: FlexBody, xy: tuple[float, float], yaw: float) -> np.ndarray:
    """Rest shape rotated by ``yaw`` (radians, about z) and moved to ``xy`` -> positions [N, 3]."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return body.points @ rot.T + np.array([xy[0], xy[1], 0.0])
