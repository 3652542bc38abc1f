"""The flier's constraint families, each a :class:`~warpboard.model.ConstraintFamily` record, of
the two models (``SimConfig.model``).

"paper" (:func:`paper_families`, the default): paper is inextensible and bends.

- structural: grid neighbours along rows, then along columns, projected both ways along the
  pair's direction at the substep's start (SHAKE, over-relaxed: kernels/constraints.py), from
  the top row down (a board's pins hold fliers at their tops);
- shear: both diagonals of each cell, the same projection but against stretch only: a sheet
  sheared in its plane buckles out of it, and rigid diagonals would make the grid's cells stiff
  against the bending that buckling is (the seed's shear held paper bent in an arc 1.5-3 % over
  its length);
- curvature: three particles along a row or a column, the isometric bending energy of Bergou et
  al. 2006 with the paper's bending stiffness D (``SimConfig.bending_stiffness``, N m); none for
  D = 0;
- twist: each cell's four corners, the plate's twist term with the same D (none for D = 0).

Curvature and twist are linear families, solved together in primal form once a substep
(kernels/bending.py) rather than projected in the sweeps. Both crease (their ``hinge``
lengths; ``SimConfig.crease_angle``, kernels/crease.py).

"chords" (:func:`chord_families`: the seed's, Provot 1995): distance constraints only.

- structural and shear as above, projected along the current direction, both ways;
- bending: two apart along rows, then along columns (rest: twice the cell's width, height).

Projected in that order they are the seed's Gauss-Seidel grid order (grid.build_constraints);
the paper model's stretch families run in the reverse order.
"""

from __future__ import annotations

import functools

import numpy as np

from . import grid
from .kernels.constraints import distance_projection, shake_projection
from .model import ConstraintFamily


def _pairs(nx: int, ny: int, kinds: tuple[int, ...]) -> np.ndarray:
    i, j, k = grid.build_constraints(nx, ny)
    sel = np.isin(k, kinds)
    return np.stack([i[sel], j[sel]], axis=1)


def _rows(nx: int, ny: int, kinds: tuple[int, ...]) -> np.ndarray:
    _, _, k = grid.build_constraints(nx, ny)
    k = k[np.isin(k, kinds)]
    return np.searchsorted(np.asarray(kinds), k)


def _top_down(build):
    """``build(nx, ny, kinds)`` in reverse: the paper's stretch families from the top row down,
    so that a Gauss-Seidel sweep carries the hold of pins at a flier's top (where a board's
    pins are) through the whole sheet at once, rather than a row a sweep."""

    def reversed_build(nx: int, ny: int, kinds: tuple[int, ...]) -> np.ndarray:
        return build(nx, ny, kinds)[::-1].copy()

    reversed_build.__name__ = f"{build.__name__}_top_down"
    return reversed_build


def _lengths(kinds: tuple[int, ...]):
    """Rest lengths of kinds ``kinds`` of grid.KIND_OFFSETS, (len(kinds), k) m, as grid.rest_lengths."""

    def rest(dx, dy):
        return grid.rest_lengths(dx, dy)[list(kinds)]

    return rest


def _projector(mode: str):
    def project(scalar):
        return distance_projection(scalar, mode)

    project.__name__ = f"distance_{mode}"
    return project


@functools.cache
def chord_families(sqrt: str = "approx", xpbd: bool = False, compliance: float = 0.0,
                   bending_compliance: float = 0.0) -> tuple[ConstraintFamily, ...]:
    """The structural, shear and bending families, projected with Jakobsen's approximate square
    root (``sqrt="approx"``) or the exact one, or with XPBD (``xpbd``: every family, its
    multiplier kept; stretch and shear at ``compliance``, bending at ``bending_compliance``, m/N).
    Made once per settings, so boards of the same settings share compiled kernels."""
    project = _projector("xpbd" if xpbd else sqrt)
    family = functools.partial(ConstraintFamily, arity=2, project=project)
    structural = grid.STRUCTURAL_KINDS
    return (
        family("structural", indices=functools.partial(_pairs, kinds=structural), rest=_lengths(structural),
               rest_rows=functools.partial(_rows, kinds=structural), compliance=compliance, stretch=True),
        family("shear", indices=functools.partial(_pairs, kinds=grid.SHEAR_KINDS), rest=_lengths(grid.SHEAR_KINDS),
               compliance=compliance, stretch=True),
        family("bending", indices=functools.partial(_pairs, kinds=grid.BENDING_KINDS),
               rest=_lengths(grid.BENDING_KINDS), rest_rows=functools.partial(_rows, kinds=grid.BENDING_KINDS),
               compliance=bending_compliance),
    )


def curvature_stencils(nx: int, ny: int) -> np.ndarray:
    """(C, 3) particle indices of the curvature stencils: along each row (left to right, rows
    bottom to top), then along each column."""
    p = np.arange(nx * ny).reshape(ny, nx)
    rows = np.stack([p[:, :-2], p[:, 1:-1], p[:, 2:]], axis=-1).reshape(-1, 3)
    cols = np.stack([p[:-2, :], p[1:-1, :], p[2:, :]], axis=-1).reshape(-1, 3)
    return np.concatenate([rows, cols]).astype(np.int64)


def curvature_rows(nx: int, ny: int) -> np.ndarray:
    """The rest row of each stencil of :func:`curvature_stencils`: 0 a row inside, 1 a row on the
    sheet's top or bottom edge (half a cell's strip), 2 a column inside, 3 a column on an edge."""
    r = np.repeat(np.arange(ny), max(nx - 2, 0))
    c = np.tile(np.arange(nx), max(ny - 2, 0))
    return np.concatenate([np.where((r == 0) | (r == ny - 1), 1, 0),
                           np.where((c == 0) | (c == nx - 1), 3, 2)]).astype(np.int64)


def curvature_rest(dx, dy):
    """s^3 / w of each rest row of :func:`curvature_rows` (m^2): a stencil along cells of side s
    stands for a strip w wide, and its stiffness is k = D w / s^3 (N/m)."""
    dx, dy = np.asarray(dx, dtype=np.float64), np.asarray(dy, dtype=np.float64)
    return np.stack([dx ** 3 / dy, dx ** 3 / (0.5 * dy), dy ** 3 / dx, dy ** 3 / (0.5 * dx)])


def curvature_hinge(dx, dy):
    """The hinge length of each rest row of :func:`curvature_rows` (m): a stencil along cells of
    side s bent by theta at its middle has C = 2 s sin(theta / 2) along its normal, s theta for
    a small one."""
    dx, dy = np.asarray(dx, dtype=np.float64), np.asarray(dy, dtype=np.float64)
    return np.stack([dx, dx, dy, dy])


def shake_both(scalar):
    """The structural links' projection (``shake_projection``, both ways, over-relaxed)."""
    return shake_projection(scalar, False)


def shake_stretch(scalar):
    """The shear diagonals' projection (``shake_projection``, against stretch only, over-relaxed)."""
    return shake_projection(scalar, True)


def shake_both_plain(scalar):
    """``shake_both`` without over-relaxation (one sweep a substep)."""
    return shake_projection(scalar, False, False)


def shake_stretch_plain(scalar):
    """``shake_stretch`` without over-relaxation (one sweep a substep)."""
    return shake_projection(scalar, True, False)


def twist_cells(nx: int, ny: int) -> np.ndarray:
    """(C, 4) particle indices of each cell's corners (x_00, x_10, x_01, x_11), row by row."""
    p = np.arange(nx * ny).reshape(ny, nx)
    return np.stack([p[:-1, :-1], p[:-1, 1:], p[1:, :-1], p[1:, 1:]], axis=-1).reshape(-1, 4).astype(np.int64)


def twist_hinge(dx, dy):
    """dx dy / sqrt(dx^2 + dy^2) (m): a cell folded by a small theta along its diagonal (a
    corner folded over at 45 degrees) lifts the far corner by its distance from the diagonal
    times theta, and C . n is that."""
    dx, dy = np.asarray(dx, dtype=np.float64), np.asarray(dy, dtype=np.float64)
    return (dx * dy / np.sqrt(dx * dx + dy * dy))[None]


def twist_rest(dx, dy):
    """dx dy / 2 (m^2): a cell's twist stiffness is k = 2 D / (dx dy) = D / rest (N/m)."""
    return (0.5 * np.asarray(dx, dtype=np.float64) * np.asarray(dy, dtype=np.float64))[None]


@functools.cache
def paper_families(bending_stiffness: float, sweeps: int) -> tuple[ConstraintFamily, ...]:
    """The paper model's structural, shear, curvature and twist families for a bending
    stiffness D (N m; no bending family for 0) and ``sweeps`` constraint sweeps a substep (one
    sweep is not over-relaxed). Made once per settings."""
    structural = grid.STRUCTURAL_KINDS
    both, one_way = (shake_both, shake_stretch) if sweeps > 1 else (shake_both_plain, shake_stretch_plain)
    out = [
        ConstraintFamily("structural", 2, both,
                         indices=functools.partial(_top_down(_pairs), kinds=structural), rest=_lengths(structural),
                         rest_rows=functools.partial(_top_down(_rows), kinds=structural), stretch=True, reads_start=True),
        ConstraintFamily("shear", 2, one_way,
                         indices=functools.partial(_top_down(_pairs), kinds=grid.SHEAR_KINDS),
                         rest=_lengths(grid.SHEAR_KINDS),
                         rest_rows=functools.partial(_top_down(_rows), kinds=grid.SHEAR_KINDS),
                         stretch=True, reads_start=True, unilateral=True),
    ]
    if bending_stiffness > 0.0:
        out.append(ConstraintFamily("curvature", 3, None, indices=curvature_stencils,
                                    rest=curvature_rest, rest_rows=curvature_rows,
                                    compliance=1.0 / bending_stiffness, coefficients=(1.0, -2.0, 1.0),
                                    hinge=curvature_hinge))
        out.append(ConstraintFamily("twist", 4, None, indices=twist_cells, rest=twist_rest,
                                    compliance=1.0 / bending_stiffness, coefficients=(1.0, -1.0, -1.0, 1.0),
                                    hinge=twist_hinge))
    return tuple(out)


def families_for(config) -> tuple[ConstraintFamily, ...]:
    """The families of the model of ``config`` (a SimConfig)."""
    if config.model == "paper":
        return paper_families(config.bending_stiffness, config.iterations)
    return chord_families(config.sqrt, config.xpbd, config.compliance, config.bending_compliance)
