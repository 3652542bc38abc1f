"""The model: what does not change as the board steps.

- :class:`ConstraintFamily`: one kind of constraint of a flier's grid, as data (its arity, its
  particle indices, its rest data and compliance) plus one value-level projection function. The
  paper's own families are in :mod:`warpboard.families`; a new family is one record and one
  function, and every design of the step runs it (docs/architecture.md).
- :class:`Topology`: every family of one grid shape, in the order the solver projects them, with
  what the designs derive from them (colours, dependency levels, particle degrees). Host arrays,
  built once per grid shape and finalised on a device.
- :class:`GroupModel`: the model of one group of fliers (one grid shape and substep count): the
  topology, and each flier's rest data, cell, stacking height and inverse masses, by slot.
- :class:`Model`: the board's groups.

Units: metres, kilograms, seconds. Arrays are particle-major and flier-minor: ``a[p, slot]``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Callable

import numpy as np
import warp as wp

from . import grid
from .kernels.types import group_structs, vec_types

#: the arities a family may have (the designs gather and scatter this many particles a constraint)
ARITIES = (2, 3, 4)
#: particle indices are packed in 10 bits in the tiled design's slot table, rest rows in 11
MAX_REST_ROWS = 2048


@dataclasses.dataclass(frozen=True, eq=False)
class ConstraintFamily:
    """A kind of constraint of a flier's particle grid: data plus one projection.

    Attributes:
        name: what it is called (in reports and errors).
        arity: particles per constraint, 2 to 4.
        project: the value-level projection, a ``wp.func`` (or a function of the Warp scalar type
            returning one, for families that run in float64 too) of the form::

                project(x_0, ..., x_{k-1}: vec3, w_0, ..., w_{k-1}: float, rest: float,
                        alpha: float, lam: float) -> (dx_0, ..., dx_{k-1}: vec3, lam: float)

            given the particles' positions (m) and inverse masses (1/kg, 0 for a held one), the
            constraint's rest value, ``alpha`` = compliance / h^2 (1/kg, 0 when rigid) and its
            XPBD multiplier so far this substep (0 at its start), the corrections to add to each
            position (m) and the new multiplier. Gauss-Seidel adds the corrections at once,
            Jacobi averages them; a constraint whose particles are all held is not projected.
            With ``reads_start`` the particles' positions at the substep's start (m) follow the
            positions: ``project(x_0, ..., x_{k-1}, q_0, ..., q_{k-1}, w_0, ...)``.
        indices: ``indices(nx, ny) -> (C, arity)`` particle indices ``r * nx + c`` of each
            constraint of an ``nx`` x ``ny`` grid, in the order Gauss-Seidel projects them.
        rest: ``rest(dx, dy) -> (R, k)`` the family's R rest values of each of k fliers of cell
            width ``dx`` and height ``dy`` (m, shape (k,)).
        rest_rows: ``rest_rows(nx, ny) -> (C,)`` which of the R rest values each constraint
            uses; None: the first, for all.
        compliance: XPBD compliance, m/N (0: rigid); ``alpha`` is it over h^2.
        multiplier: whether a compliant family keeps an XPBD multiplier through the substep's
            sweeps (False: ``lam`` is 0 at every projection and what it returns is dropped).
        reads_start: whether ``project`` takes the positions at the substep's start too.
        unilateral: whether its constraints resist stretch only (a shear diagonal of paper, which
            shortens where the sheet bends across it): :func:`warpboard.stretch` counts their
            stretch and not their shortening.
        stretch: whether its constraints are the paper's in-plane ones, whose strain
            :func:`warpboard.stretch` measures and whose compression on the board lifts paper
            turned over flat (pairs only).
        coefficients: for a linear family, the weights ``b`` of its particles in ``C = sum_a b_a
            x_a``, a quadratic energy ``k/2 |C|^2`` with ``k = 1 / (rest * compliance)`` (N/m):
            the designs solve the group's linear families together in primal form once a
            substep, before the sweeps (kernels/bending.py), and ``project`` is not used (it may
            be None); None: the family is projected in the sweeps.
        hinge: for a linear family that creases (kernels/crease.py), ``hinge(dx, dy) -> (R, k)``
            the length L of each rest row (m) such that a hinge of its constraint bent by a small
            angle theta about the sheet's normal gives ``C . n = L theta``; None: it never creases.
    """

    name: str
    arity: int
    project: Any
    indices: Callable[[int, int], np.ndarray]
    rest: Callable[[np.ndarray, np.ndarray], np.ndarray]
    rest_rows: Callable[[int, int], np.ndarray] | None = None
    compliance: float = 0.0
    stretch: bool = False
    multiplier: bool = True
    reads_start: bool = False
    unilateral: bool = False
    coefficients: tuple[float, ...] | None = None
    hinge: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"a constraint family's name must be a non-empty string, got {self.name!r}")
        if isinstance(self.arity, bool) or self.arity not in ARITIES:
            raise ValueError(f"family {self.name!r}: arity must be one of {ARITIES}, got {self.arity!r}")
        for field in ("indices", "rest"):
            if not callable(getattr(self, field)):
                raise TypeError(f"family {self.name!r}: {field} must be callable, got {getattr(self, field)!r}")
        if self.rest_rows is not None and not callable(self.rest_rows):
            raise TypeError(f"family {self.name!r}: rest_rows must be callable or None, got {self.rest_rows!r}")
        if not (isinstance(self.project, wp.Function) or callable(self.project)
                or (self.project is None and self.coefficients is not None)):
            raise TypeError(f"family {self.name!r}: project must be a wp.func (None only for a linear family), "
                            f"got {self.project!r}")
        c = self.compliance
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) or not 0.0 <= c <= 1e12:
            raise ValueError(f"family {self.name!r}: compliance must be a number in [0, 1e12] m/N, got {c!r}")
        for field in ("multiplier", "reads_start", "stretch", "unilateral"):
            if not isinstance(getattr(self, field), bool):
                raise TypeError(f"family {self.name!r}: {field} must be a bool, got {getattr(self, field)!r}")
        b = self.coefficients
        if b is not None:
            if (not isinstance(b, tuple) or len(b) != self.arity
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in b)):
                raise ValueError(f"family {self.name!r}: coefficients must be a tuple of {self.arity} finite numbers, "
                                 f"got {b!r}")
            if not self.compliance > 0.0:
                raise ValueError(f"family {self.name!r}: a linear family needs a compliance > 0 (k = 1 / (rest "
                                 f"compliance)), got {self.compliance!r}")
            if self.stretch or self.unilateral or self.reads_start:
                raise ValueError(f"family {self.name!r}: a linear family is neither stretch, unilateral nor reads_start")
        if self.hinge is not None and (not callable(self.hinge) or b is None):
            raise TypeError(f"family {self.name!r}: hinge must be callable, and only for a linear family, "
                            f"got {self.hinge!r}")
        if self.stretch and self.arity != 2:
            raise ValueError(f"family {self.name!r}: only pairs can be stretch constraints, got arity {self.arity}")

    def projection(self, scalar=wp.float32):
        """The projection ``wp.func`` for ``scalar`` precision (None for a linear family without one)."""
        if self.project is None or isinstance(self.project, wp.Function):
            return self.project
        return self.project(scalar)

    @property
    def linear(self) -> bool:
        """Whether the family is a linear one, solved in primal form rather than projected."""
        return self.coefficients is not None

    @property
    def keeps_multiplier(self) -> bool:
        """Whether the designs keep an XPBD multiplier per constraint of this family."""
        return self.compliance > 0.0 and self.multiplier and not self.linear

    def rest_count(self) -> int:
        """R: how many rest values each flier keeps for this family."""
        return int(np.asarray(self.rest(np.ones(1), np.ones(1))).shape[0])


def greedy_colours(index: np.ndarray, n: int, capacity: int) -> np.ndarray:
    """A colour per constraint (rows of ``index``, particle indices) such that no two of a colour
    share a particle and no colour has more than ``capacity`` members; greedy in row order, each
    constraint taking the lowest colour free at all its particles."""
    taken = [set() for _ in range(n)]
    counts: list[int] = []
    out = np.empty(len(index), dtype=np.int64)
    for c, row in enumerate(index.tolist()):
        k = 0
        while k < len(counts) and (counts[k] >= capacity or any(k in taken[p] for p in row)):
            k += 1
        if k == len(counts):
            counts.append(0)
        counts[k] += 1
        for p in row:
            taken[p].add(k)
        out[c] = k
    return out


def dependency_levels(rows: list[list[int]], n: int) -> np.ndarray:
    """A level per constraint (in projection order): one more than the highest level of the
    constraints before it that share a particle with it. No two constraints of a level share a
    particle, and each particle's constraints come in order level by level, so projecting the
    levels in turn, each in parallel, is Gauss-Seidel in that order, bit for bit."""
    last = np.full(n, -1, dtype=np.int64)
    levels = np.empty(len(rows), dtype=np.int64)
    for c, row in enumerate(rows):
        level = max(last[p] for p in row) + 1
        levels[c] = level
        for p in row:
            last[p] = level
    return levels


def colour_capacity(constraint_count: int) -> int:
    """Most constraints of one colour: a multiple of 32 (a warp) chosen so that the colours number
    about 14, near the fewest possible for the paper's families (a particle has up to 12)."""
    return 32 * max(1, -(-constraint_count // (32 * 14)))


class Topology:
    """Every constraint family of an ``nx`` x ``ny`` grid, in projection order.

    ``colored``: each family's constraints sorted by colour (greedy, see :func:`greedy_colours`;
    the "colored" solver); else each in its own build order (grid order). Families are projected
    one after the other, in the order given.
    """

    def __init__(self, nx: int, ny: int, families: tuple[ConstraintFamily, ...], colored: bool):
        self.nx, self.ny, self.n = nx, ny, nx * ny
        self.families = families
        self.colored = colored
        counts = []
        built = []
        for fam in families:
            index = np.asarray(fam.indices(nx, ny), dtype=np.int64).reshape(-1, fam.arity)
            if index.size and (index.min() < 0 or index.max() >= self.n):
                raise ValueError(f"family {fam.name!r} has particle indices outside the {nx} x {ny} grid")
            r = fam.rest_count()
            rows = (np.zeros(len(index), dtype=np.int64) if fam.rest_rows is None
                    else np.asarray(fam.rest_rows(nx, ny), dtype=np.int64).reshape(-1))
            if rows.shape != (len(index),) or (rows.size and (rows.min() < 0 or rows.max() >= r)):
                raise ValueError(f"family {fam.name!r}: rest_rows must give one row in [0, {r}) per constraint")
            built.append((index, rows, r))
            counts.append(len(index))
        self.constraint_count = int(sum(counts))
        self.lanes = colour_capacity(self.constraint_count)
        self.index: list[np.ndarray] = []  #: per family, (C, arity) in projection order
        self.rest_rows: list[np.ndarray] = []  #: per family, (C,) rows of the group's rest table
        self.colours: list[np.ndarray] = []  #: per family, (C,) colour (colored order only; else zeros)
        self.rest_offset: list[int] = []
        offset = 0
        for fam, (index, rows, r) in zip(families, built):
            if colored:
                colours = greedy_colours(index, self.n, self.lanes)
                order = np.argsort(colours, kind="stable")
                index, rows, colours = index[order], rows[order], colours[order]
            else:
                colours = np.zeros(len(index), dtype=np.int64)
            self.index.append(index)
            self.rest_rows.append(rows + offset)
            self.colours.append(colours)
            self.rest_offset.append(offset)
            offset += r
        self.rest_row_count = offset
        if offset > MAX_REST_ROWS:
            raise ValueError(f"the families keep {offset} rest values a flier, over {MAX_REST_ROWS}")
        self.first = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        entries = [0]
        for fam, c in zip(families, counts):
            entries.append(entries[-1] + fam.arity * c)
        self.entry = np.asarray(entries, dtype=np.int64)
        self.degree = np.zeros(self.n, dtype=np.float32)
        for index in self.index:
            np.add.at(self.degree, index.ravel(), 1.0)
        pairs, rows = [], []
        for fam, index, r in zip(families, self.index, self.rest_rows):
            if fam.stretch:
                pairs.append(index)
                rows.append(r)
        self.stretch_pairs = np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)
        self.stretch_rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
        self.triangles = grid.triangles(nx, ny)
        self.edges = grid.edges(nx, ny)
        self._device: dict = {}

    def ordered_rows(self) -> list[list[int]]:
        """Every constraint's particles, family after family, in projection order."""
        return [row for index in self.index for row in index.tolist()]

    def levels(self) -> np.ndarray:
        """:func:`dependency_levels` of the projection order (every family, in turn)."""
        return dependency_levels(self.ordered_rows(), self.n)

    def family_of_row(self) -> list[int]:
        """The family of each rest row."""
        out = []
        for k, fam in enumerate(self.families):
            out += [k] * fam.rest_count()
        return out

    def arrays(self, device) -> dict:
        """The topology's device arrays on ``device`` (made once)."""
        key = str(device)
        if key not in self._device:
            fams = np.stack([self.first[:-1], self.first[1:] - self.first[:-1], self.entry[:-1]], axis=1)
            flat = np.concatenate([i.ravel() for i in self.index]) if self.index else np.zeros(0)
            rest = np.concatenate(self.rest_rows) if self.rest_rows else np.zeros(0)

            def ints(a):
                a = np.asarray(a, dtype=np.int32).reshape(-1)
                return wp.array(a if a.size else np.zeros(1, dtype=np.int32), dtype=int, device=device)

            self._device[key] = {
                "families": wp.array(fams.astype(np.int32).reshape(-1, 3) if len(fams) else np.zeros((1, 3), np.int32),
                                     dtype=wp.vec3i, device=device),
                "con_index": ints(flat),
                "con_rest": ints(rest),
                "degree32": wp.array(np.maximum(self.degree, 1.0), dtype=wp.float32, device=device),
                "degree64": wp.array(np.maximum(self.degree, 1.0).astype(np.float64), dtype=wp.float64, device=device),
                "stretch_index": ints(self.stretch_pairs),
                "stretch_rest": ints(self.stretch_rows),
            }
        return self._device[key]


@functools.cache
def topology(nx: int, ny: int, families: tuple[ConstraintFamily, ...], colored: bool) -> Topology:
    """The :class:`Topology` of a grid shape, families and order (made once)."""
    return Topology(nx, ny, families, colored)


def _grown(arr: wp.array, capacity: int, fill=0) -> wp.array:
    """``arr`` with its last Warp axis (the slots) grown to ``capacity``, the old slots kept."""
    old = arr.numpy()
    axis = arr.ndim - 1
    host = np.full(old.shape[:axis] + (capacity,) + old.shape[axis + 1:], fill, dtype=old.dtype)
    host[(slice(None),) * axis + (slice(0, arr.shape[-1]),)] = old
    return wp.array(host, dtype=arr.dtype, device=arr.device)


class GroupModel:
    """The model of a group of fliers of one grid shape and substep count.

    Attributes:
        key: ``(ny, nx, substeps)``.
        topology: the group's :class:`Topology` (its families and their order).
        substeps: Verlet steps a frame; ``h``: the substep, s.
        capacity: slots; ``count``: fliers in them; ``slots``: the Flier in each (or None).
        hinge: (rest rows, slots) each family's hinge lengths (:meth:`hinge_data`), m, for the
            creases (kernels/crease.py).
        rest, cell, z_floor, inv_mass: device arrays (see ``GroupModel`` in kernels/types.py),
            with host copies ``rest_host`` and ``z_floor_host``, and ``base_inv_mass`` (the
            inverse masses that no pin or finger has zeroed, 1/kg).
    """

    def __init__(self, key, topo: Topology, dt: float, precision: str, device, capacity: int = 8):
        self.key = key
        self.ny, self.nx, self.substeps = key
        self.n = self.nx * self.ny
        self.topology = topo
        self.h = dt / self.substeps
        self.device = device
        self.precision = precision
        self.scalar = wp.float64 if precision == "float64" else wp.float32
        self.vec2, self.vec3, self.vec4 = vec_types(self.scalar)
        self.np_dtype = np.float64 if precision == "float64" else np.float32
        self.mass_weights = grid.mass_weights(self.nx, self.ny)
        self.capacity = 0
        self.count = 0
        self.slots: list = []
        self.free: list[int] = []
        r = topo.rest_row_count
        self.rest = wp.zeros((max(r, 1), 0), dtype=self.scalar, device=device)
        self.hinge = wp.zeros((max(r, 1), 0), dtype=self.scalar, device=device)
        self.cell = wp.zeros((3, 0), dtype=self.scalar, device=device)
        self.z_floor = wp.zeros(0, dtype=self.scalar, device=device)
        self.inv_mass = wp.zeros((self.n, 0), dtype=self.scalar, device=device)
        self.rest_host = np.zeros((max(r, 1), 0), dtype=self.np_dtype)
        self.cell_host = np.zeros((3, 0), dtype=self.np_dtype)
        self.z_floor_host = np.zeros(0, dtype=self.np_dtype)
        self.base_inv_mass = np.zeros((self.n, 0), dtype=np.float64)
        self.grow(capacity)

    def grow(self, capacity: int) -> None:
        """Room for ``capacity`` slots (device arrays reallocated, fliers kept)."""
        old = self.capacity
        if capacity <= old:
            return
        for name in ("rest", "hinge", "cell", "z_floor", "inv_mass"):
            setattr(self, name, _grown(getattr(self, name), capacity))

        def pad(a):
            out = np.zeros(a.shape[:-1] + (capacity,), dtype=a.dtype)
            out[..., :old] = a
            return out

        self.rest_host, self.cell_host = pad(self.rest_host), pad(self.cell_host)
        self.z_floor_host, self.base_inv_mass = pad(self.z_floor_host), pad(self.base_inv_mass)
        self.slots.extend([None] * (capacity - old))
        self.free.extend(range(capacity - 1, old - 1, -1))
        self.capacity = capacity

    def take_slots(self, k: int) -> list[int]:
        """``k`` free slots (the caller grows every part of the group first: see Board)."""
        return [self.free.pop() for _ in range(k)]

    def active_slots(self) -> np.ndarray:
        """The slots that hold a flier, in slot order."""
        return np.array([s for s, f in enumerate(self.slots) if f is not None], dtype=np.int64)

    def hinge_data(self, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Every family's hinge lengths (ConstraintFamily.hinge, m; 0 for a family that never
        creases) of fliers of cells ``dx`` x ``dy`` (m, (k,)): (rest rows, k)."""
        rows = [np.zeros((f.rest_count(), len(dx))) if f.hinge is None
                else np.asarray(f.hinge(dx, dy), dtype=np.float64).reshape(f.rest_count(), len(dx))
                for f in self.topology.families]
        return np.concatenate(rows) if rows else np.zeros((1, len(dx)))

    def rest_data(self, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Every family's rest values of fliers of cells ``dx`` x ``dy`` (m, (k,)): (rest rows, k)."""
        rows = [np.asarray(f.rest(dx, dy), dtype=np.float64).reshape(f.rest_count(), len(dx))
                for f in self.topology.families]
        return np.concatenate(rows) if rows else np.zeros((1, len(dx)))

    def struct(self, bounds):
        """The ``GroupModel`` Warp struct of this group (kernels/types.py)."""
        m = group_structs(self.scalar)[0]()
        t = self.topology.arrays(self.device)
        m.nx, m.ny = self.nx, self.ny
        m.bounds = self.vec3(*bounds)
        m.families, m.con_index, m.con_rest = t["families"], t["con_index"], t["con_rest"]
        m.degree = t["degree64"] if self.scalar == wp.float64 else t["degree32"]
        m.stretch_index, m.stretch_rest = t["stretch_index"], t["stretch_rest"]
        m.rest, m.cell, m.z_floor, m.inv_mass = self.rest, self.cell, self.z_floor, self.inv_mass
        return m


class Model:
    """The board's static data: its size and settings, and a :class:`GroupModel` per grid shape and
    substep count (``groups``, keyed ``(ny, nx, substeps)``). ``version`` counts the changes of its
    layout (fliers added or removed, groups grown): a frame captured at one version is captured
    again at the next."""

    def __init__(self, size, config, families: tuple[ConstraintFamily, ...], device):
        self.size = size
        self.config = config
        self.families = families
        self.device = device
        self.groups: dict[tuple[int, int, int], GroupModel] = {}
        self.version = 0

    @property
    def bounds(self) -> tuple[float, float, float]:
        """The board's box: (width, height, depth), m."""
        return (self.size[0], self.size[1], self.config.depth)

    def topology(self, nx: int, ny: int) -> Topology:
        return topology(nx, ny, self.families, self.config.solver == "colored")

    def add_group(self, key) -> GroupModel:
        ny, nx, _ = key
        group = GroupModel(key, self.topology(nx, ny), self.config.dt, self.config.precision, self.device)
        self.groups[key] = group
        self.version += 1
        return group
