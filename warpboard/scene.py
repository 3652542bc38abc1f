"""The public API: a :class:`Board` of paper fliers, their pushpins and the fingers grabbing them.

Coordinates are metres on the board: its plane is z = 0 with the lower-left corner at the
origin, x to the right, y up and z toward the viewer. Time is in seconds. A flier's texture
coordinates (u, v) run along its own x (left to right) and y (bottom to top), both in [0, 1].

The board is thin over the solver's data (docs/architecture.md): ``board.model`` (the fliers'
topology, rest data and masses), ``board.state`` (positions and counters), ``board.control`` (the
wind, the fingers' targets, the pins' anchors) and ``board.solver``, which steps them. Fliers of
the same particle-grid shape and substep count share a group of device arrays, laid out
particle-major and flier-minor (``pos[p, slot]``) so that the threads of one warp, one flier
each, read neighbouring memory.
"""

from __future__ import annotations

import dataclasses
import math
import os
from numbers import Integral
from typing import Iterable, Sequence

import numpy as np
import warp as wp

from . import grid
from .config import SimConfig, Wind, check_real, check_vector
from .control import Control
from .families import families_for
from .kernels import edit, grab as grab_kernels
from .kernels import sleep as sleep_kernels
from .kernels.integrate import carries
from .kernels.types import scalar_type
from .metrics import flier_stretch
from .model import ConstraintFamily, Model
from .solver import Solver
from .state import State, crease_count

MAX_TEXTURE_PX = 16384
#: the shortest side a flier may have, m (a 0.1 mm square of 80 g/m^2 paper is 8e-10 kg)
MIN_FLIER_SIZE = 1e-4
#: the most particles one flier's grid may have (one thread steps a flier in the generic kernel;
#: a 3 m x 1 cm strip is 101 x 2 particles, a 3 m x 0.1 mm one 10,001 x 2)
MAX_FLIER_PARTICLES = 65536
_FRONT, _BACK = "front", "back"
#: the names of the slot states (kernels/sleep.py) that :meth:`Board.status` gives
STATUS = {int(sleep_kernels.AWAKE): "awake", int(sleep_kernels.ASLEEP): "asleep", int(sleep_kernels.HELD): "held",
          int(sleep_kernels.RESTORING): "restoring"}


class Flier:
    """Handle of a flier on a board (returned by :meth:`Board.add_flier`).

    Attributes: ``id`` (int, unique on its board), ``shape`` ((ny, nx) particles), ``size``
    ((width, height) m), ``texture_size`` ((width, height) px), ``center`` ((x, y) m, as added),
    ``angle`` (rad, as added), ``image`` (path or array given at creation or by
    :meth:`Board.set_image`, or None), ``image_version`` (0 at creation, +1 per ``set_image``),
    ``layer`` (stacking order: higher is on top), ``alive`` (False once removed), ``key`` (its
    group's ``(ny, nx, substeps)``: ``board.model.groups[key]`` and ``board.state.groups[key]``
    hold it) and ``slot`` (its column in that group's arrays).
    """

    __slots__ = ("board", "id", "shape", "size", "texture_size", "center", "angle", "image", "image_version",
                 "layer", "key", "slot", "_alive")

    def __init__(self, board, fid, shape, size, texture_size, center, angle, image, layer, key, slot):
        self.board = board
        self.id = fid
        self.shape = shape
        self.size = size
        self.texture_size = texture_size
        self.center = center
        self.angle = angle
        self.image = image
        self.image_version = 0
        self.layer = layer
        self.key = key
        self.slot = slot
        self._alive = True

    @property
    def alive(self) -> bool:
        return self._alive

    @property
    def particle_count(self) -> int:
        return self.shape[0] * self.shape[1]

    def __repr__(self):
        state = "" if self._alive else ", removed"
        return f"Flier(id={self.id}, shape={self.shape}, size={self.size}{state})"


class Pin:
    """A pushpin holding particle ``particle = (row, col)`` of ``flier`` at texture coordinate ``uv``;
    ``point`` is where it holds the paper on the board, (x, y, z) m."""

    __slots__ = ("board", "flier", "uv", "particle", "_point", "_alive")

    def __init__(self, board, flier, uv, particle):
        self.board = board
        self.flier = flier
        self.uv = uv
        self.particle = particle
        self._point = None
        self._alive = True

    @property
    def alive(self) -> bool:
        return self._alive

    @property
    def point(self) -> tuple[float, float, float]:
        if self._point is None:  # a pinned particle stays put (set_positions reads it again)
            self._point = tuple(float(v) for v in self.board.positions(self.flier)[self.particle])
        return self._point

    def __repr__(self):
        return f"Pin(flier={self.flier.id}, uv={self.uv}, particle={self.particle})"


class Grab:
    """A finger holding particles of ``flier``; ``point`` is the finger's (x, y) on the board, m, and
    ``held`` where it holds the paper: the finger's point, or the nearest point the paper can reach
    from its pins and the flier's other fingers without stretching (the grab lags behind a finger
    pulled beyond that reach, and follows it again once it comes back). With the paper model a
    finger lifts the paper over LIFT_TIME rather than in the frame that it touches: ``lifted`` is
    the share of ``SimConfig.lift`` reached. With collisions, a finger slides off paper that other
    paper holds back from it by more than its reach (``grab_radius``, at least MIN_SLIP), or that
    the fail-safe held back leaving it stretched by more than SLIP_STRETCH: the grab ends as if
    released, and ``slipped`` is True."""

    __slots__ = ("board", "flier", "particles", "offsets", "point", "held", "lifted", "slipped", "_alive")

    def __init__(self, board, flier, particles, offsets, point):
        self.board = board
        self.flier = flier
        self.particles = particles  # flat particle indices, int32 array
        self.offsets = offsets  # (k, 2) particle xy minus finger xy at grab time, m
        self.point = point
        self.held = point
        self.lifted = 1.0 if board.config.model == "chords" else 0.0
        self.slipped = False
        self._alive = True

    @property
    def alive(self) -> bool:
        return self._alive

    def __repr__(self):
        return f"Grab(flier={self.flier.id}, particles={len(self.particles)}, point={self.point})"


@dataclasses.dataclass(frozen=True)
class Hit:
    """Result of :meth:`Board.pick`: the topmost flier under a point."""

    flier: Flier
    uv: tuple[float, float]  #: texture coordinate at the hit
    point: tuple[float, float, float]  #: hit position, m
    side: str  #: "front" (the printed side faces the viewer) or "back" (a folded-over part)


PROGRESS_FRAMES = 1000  #: runs at least this long show a progress bar unless told otherwise


def _wants_progress(progress, frames: int) -> bool:
    if progress is None:
        return frames >= PROGRESS_FRAMES and os.environ.get("WARPBOARD_PROGRESS", "1") != "0"
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be True, False or None, got {progress!r}")
    return progress


def _check_pair(name, value, **limits):
    return check_vector(name, value, 2, **limits)


def _check_texture_size(value) -> tuple[int, int]:
    try:
        items = tuple(value)
    except TypeError:
        raise TypeError(f"texture_size must be (width, height) pixels, got {value!r}") from None
    if len(items) != 2:
        raise ValueError(f"texture_size must be (width, height) pixels, got {value!r}")
    for v in items:
        if isinstance(v, bool) or not isinstance(v, Integral):
            raise TypeError(f"texture_size must hold integers, got {value!r}")
        if not 0 <= v <= MAX_TEXTURE_PX:
            raise ValueError(f"texture_size must be within [0, {MAX_TEXTURE_PX}] px, got {value!r}")
    return int(items[0]), int(items[1])


def _check_uv(value) -> tuple[float, float]:
    uv = _check_pair("uv", value)
    if not all(0.0 <= c <= 1.0 for c in uv):
        raise ValueError(f"uv must be within [0, 1] x [0, 1], got {value!r}")
    return uv


def _length(name, values) -> int:
    try:
        return len(values)
    except TypeError:
        raise TypeError(f"{name} must be a sequence, got {values!r}") from None


def _floats(row) -> tuple[float, ...]:
    """A row of numbers as plain floats, for messages."""
    return tuple(float(v) for v in row)


def _pairs(name, values, k, positive=False) -> np.ndarray:
    """``values`` as a (k, 2) float64 array of finite (and, if ``positive``, > 0) numbers; on a
    bad entry, the error of :func:`_check_pair` for that entry."""
    limits = dict(low=0.0, low_open=True) if positive else {}
    try:
        a = np.asarray(values, dtype=np.float64)
        ok = a.shape == (k, 2) and np.isfinite(a).all() and (not positive or (a > 0).all())
    except (TypeError, ValueError):
        ok = False
    if not ok:
        for v in values:
            _check_pair(name, v, **limits)
        raise ValueError(f"{name}s must be (x, y) pairs, got {values!r}")
    return a


def _scalars(name, values, k) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=np.float64)
        ok = a.shape == (k,) and np.isfinite(a).all()
    except (TypeError, ValueError):
        ok = False
    if not ok:
        if _length(name + "s", values) != k:
            raise ValueError(f"add_fliers needs one {name} per size: got {k} sizes and {len(values)} {name}s")
        for v in values:
            check_real(name, v)
    return a


def _pin_table(pin_lists) -> tuple[np.ndarray, np.ndarray]:
    """Flatten per-flier pin lists into (owner index (n,), uv (n, 2)), validating each uv."""
    try:
        a = np.asarray(pin_lists, dtype=np.float64)  # fast path: the same number of pins per flier
        if a.ndim == 3 and a.shape[2] == 2 and np.isfinite(a).all() and ((a >= 0) & (a <= 1)).all():
            return np.repeat(np.arange(a.shape[0]), a.shape[1]), a.reshape(-1, 2)
    except (TypeError, ValueError):
        pass
    owner, uvs = [], []
    for i, pl in enumerate(pin_lists):
        for uv in pl:
            uvs.append(_check_uv(uv))
            owner.append(i)
    return np.asarray(owner, dtype=np.int64), np.asarray(uvs, dtype=np.float64).reshape(-1, 2)


def _check_image(image):
    if image is None:
        return None
    if isinstance(image, (str, os.PathLike)):
        path = os.fspath(image)
        if not os.path.isfile(path):
            raise ValueError(f"image file does not exist: {path!r}")
        return path
    if isinstance(image, np.ndarray):
        if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (3, 4)) or image.size == 0:
            raise ValueError(f"image array must be (H, W), (H, W, 3) or (H, W, 4), got shape {image.shape}")
        if image.dtype != np.uint8:
            raise TypeError(f"image array must be uint8, got {image.dtype}")
        return image.copy()
    raise TypeError(f"image must be a file path, a uint8 array or None, got {type(image).__name__}")


class _LayerMap:
    """Stacking order: a new flier goes on top of every flier whose footprint it overlaps.

    A coarse grid over the board keeps, per cell, the highest layer covering it, so placing a
    flier costs O(cells it covers) rather than O(fliers on the board).
    """

    def __init__(self, width: float, height: float):
        self.cell = max(0.01, math.sqrt(width * height / 1.0e6))
        self.top = np.full((int(height / self.cell) + 1, int(width / self.cell) + 1), -1, dtype=np.int32)

    def place_many(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Layers of fliers with footprints ``lo[k]``..``hi[k]`` (k, 2), placed in order."""
        ny, nx = self.top.shape
        c0 = np.clip((lo[:, 0] / self.cell).astype(np.int64), 0, nx - 1).tolist()
        r0 = np.clip((lo[:, 1] / self.cell).astype(np.int64), 0, ny - 1).tolist()
        c1 = (np.clip((hi[:, 0] / self.cell).astype(np.int64), 0, nx - 1) + 1).tolist()
        r1 = (np.clip((hi[:, 1] / self.cell).astype(np.int64), 0, ny - 1) + 1).tolist()
        top = self.top
        out = np.empty(len(lo), dtype=np.int64)
        for k in range(len(lo)):
            region = top[r0[k]:r1[k], c0[k]:c1[k]]
            layer = int(region.max()) + 1
            region[...] = layer
            out[k] = layer
        return out


class Board:
    """A bulletin board of paper fliers simulated with Warp.

    Args:
        size: (width, height) of the board, m. Its lower-left corner is the origin and a ledge
            runs along its bottom edge (y = 0), on which falling fliers come to rest.
        config: solver and scene settings (:class:`SimConfig`); defaults to ``SimConfig()``.
        device: Warp device ("cpu", "cuda:0", ...); Warp's default device when None.
        families: the constraint families of every flier (:class:`~warpboard.model.ConstraintFamily`
            records, projected in this order); None: the paper's structural, shear and bending
            families under ``config`` (:func:`warpboard.families.families_for`).

    Every method validates its arguments first and raises a ValueError or TypeError naming the
    bad one, leaving the board unchanged.

    Attributes: ``model``, ``state``, ``control`` (the solver's data: docs/architecture.md) and
    ``solver`` (:class:`~warpboard.solver.Solver`).
    """

    def __init__(self, size: Sequence[float] = (2.0, 1.2), config: SimConfig | None = None, *, device=None,
                 families: Sequence[ConstraintFamily] | None = None):
        self.size = _check_pair("size", size, low=0.0, low_open=True)
        if config is None:
            config = SimConfig()
        if not isinstance(config, SimConfig):
            raise TypeError(f"config must be a SimConfig, got {type(config).__name__}")
        if families is None:
            families = families_for(config)
        else:
            families = _check_families(families, config)
        self._config = config
        self.device = wp.get_device(device)
        self.time = 0.0  #: simulated time, s
        self.frame = 0  #: frames stepped
        scalar = scalar_type(config.precision)
        self.model = Model(self.size, config, tuple(families), self.device)
        self.state = State(scalar, self.device)
        self.control = Control(config.wind, scalar, self.device)
        # the solver's settings leave the wind out: it lives in the control, and a new wind only
        # writes its buffer (a frame captured before it replays it)
        self.solver = Solver(dataclasses.replace(config, wind=None), self.device)
        self._fliers: dict[int, Flier] = {}
        self._next_id = 0
        self._pins: list[Pin] = []
        self._grabs: list[Grab] = []
        self._layers = _LayerMap(*self.size)
        self._collider = None  # paper-paper collisions (config.collisions), built on first use

    # ----------------------------------------------------------------------------- properties
    @property
    def config(self) -> SimConfig:
        return self._config

    @property
    def use_graph(self) -> bool:
        """Replay frames as a captured graph (the default on CUDA; the CPU replays recorded launches)."""
        return self.solver.use_graph

    @use_graph.setter
    def use_graph(self, value: bool) -> None:
        if not isinstance(value, bool):
            raise TypeError(f"use_graph must be a bool, got {value!r}")
        self.solver.use_graph = value

    @property
    def fliers(self) -> list[Flier]:
        """The fliers on the board, in the order they were added."""
        return list(self._fliers.values())

    @property
    def flier_count(self) -> int:
        return len(self._fliers)

    @property
    def pins(self) -> list[Pin]:
        return list(self._pins)

    @property
    def grabs(self) -> list[Grab]:
        return list(self._grabs)

    @property
    def particle_count(self) -> int:
        return sum(f.particle_count for f in self._fliers.values())

    # ----------------------------------------------------------------------------- validation
    def _check_flier(self, flier, name="flier") -> Flier:
        if not isinstance(flier, Flier):
            raise TypeError(f"{name} must be a Flier, got {type(flier).__name__}")
        if flier.board is not self:
            raise ValueError(f"{name} {flier!r} belongs to another board")
        if not flier._alive:
            raise ValueError(f"{name} {flier!r} has been removed")
        return flier

    def _check_point(self, point) -> tuple[float, float]:
        return _check_pair("point", point)

    def _check_handle(self, handle, cls, name):
        if not isinstance(handle, cls):
            raise TypeError(f"{name} must be a {cls.__name__}, got {type(handle).__name__}")
        if handle.board is not self:
            raise ValueError(f"{name} {handle!r} belongs to another board")
        if not handle._alive:
            raise ValueError(f"{name} {handle!r} is no longer active")
        return handle

    def _parts(self, flier: Flier):
        """The model, state and control groups of ``flier``, and its slot."""
        k = flier.key
        return self.model.groups[k], self.state.groups[k], self.control.groups[k], flier.slot

    # ----------------------------------------------------------------------------- fliers
    def add_flier(
        self,
        size: Sequence[float],
        texture_size: Sequence[int],
        center: Sequence[float],
        angle: float = 0.0,
        pins: Iterable[Sequence[float]] = (),
        *,
        image=None,
    ) -> Flier:
        """Add a flat flier at rest, on top of the fliers it overlaps.

        Args:
            size: (width, height), m (A4 is (0.210, 0.297)), each at least MIN_FLIER_SIZE (0.1 mm).
            texture_size: (width, height) of its content, px; sets its particle grid, with
                ``size`` keeping the cells near square (see :func:`warpboard.grid.grid_shapes`),
                of at most MAX_FLIER_PARTICLES particles.
            center: (x, y) of its centre on the board, m. The whole flier must lie on the board.
            angle: rotation counter-clockwise, rad.
            pins: texture coordinates (u, v) at which to pin it (see :meth:`pin`).
            image: its picture, a file path or a uint8 array (H, W[, 3 or 4]), used by exports.
        """
        return self.add_fliers([size], texture_size, [center], [angle], [pins], images=[image])[0]

    def add_fliers(
        self,
        sizes: Sequence[Sequence[float]],
        texture_size: Sequence[int],
        centers: Sequence[Sequence[float]],
        angles: Sequence[float] | None = None,
        pins: Sequence[Iterable[Sequence[float]]] | None = None,
        *,
        images: Sequence | None = None,
    ) -> list[Flier]:
        """Add many fliers of one texture size at once, vectorised (one upload, one launch per
        array); arguments as :meth:`add_flier`, one entry per flier. Returns their handles in
        order. Nothing is added if any entry is bad."""
        tex = _check_texture_size(texture_size)
        k = _length("sizes", sizes)
        size = _pairs("size", sizes, k, positive=True)
        if _length("centers", centers) != k:
            raise ValueError(f"add_fliers needs one center per size: got {k} sizes and {len(centers)} centers")
        center = _pairs("center", centers, k)
        angle = np.zeros(k) if angles is None else _scalars("angle", angles, k)
        pin_lists = [()] * k if pins is None else list(pins)
        image_list = [None] * k if images is None else list(images)
        if len(pin_lists) != k or len(image_list) != k:
            raise ValueError(f"add_fliers needs one pin list and one image per size: got {k} sizes, "
                             f"{len(pin_lists)} pin lists and {len(image_list)} images")
        pin_owner, pin_uv = _pin_table(pin_lists)
        image_list = [_check_image(im) for im in image_list]
        for im in image_list:
            if isinstance(im, np.ndarray):
                im.flags.writeable = False  # the board's own copy: renders and recordings key on it
        ca, sa = np.cos(angle), np.sin(angle)
        half = 0.5 * size
        ext = np.stack([np.abs(ca) * half[:, 0] + np.abs(sa) * half[:, 1],
                        np.abs(sa) * half[:, 0] + np.abs(ca) * half[:, 1]], axis=1)  # half extents of the rotated box
        lo, hi = center - ext, center + ext
        off = np.nonzero((lo < -1e-9).any(axis=1) | (hi > np.asarray(self.size) + 1e-9).any(axis=1))[0]
        if off.size:
            i = off[0]
            raise ValueError(f"flier of size {_floats(size[i])} at center {_floats(center[i])} with angle "
                             f"{float(angle[i])} does not fit on the board of size {self.size}")
        small = np.nonzero((size < MIN_FLIER_SIZE).any(axis=1))[0]
        if small.size:
            raise ValueError(f"a flier must be at least MIN_FLIER_SIZE={MIN_FLIER_SIZE} m a side, got size "
                             f"{_floats(size[small[0]])}")
        shapes = grid.grid_shapes(tex, size)  # (k, 2) rows (ny, nx)
        big = np.nonzero(shapes.prod(axis=1) > MAX_FLIER_PARTICLES)[0]
        if big.size:
            i = big[0]
            raise ValueError(f"a flier of size {_floats(size[i])} with texture {tex} would be a grid of "
                             f"{shapes[i, 1]} x {shapes[i, 0]} particles, over MAX_FLIER_PARTICLES="
                             f"{MAX_FLIER_PARTICLES} (its cells are kept at most {grid.MAX_CELL_ASPECT} times longer "
                             f"than wide)")
        if k == 0:
            return []
        for ny, nx in {tuple(r) for r in shapes.tolist()}:  # the families' indices of each new grid shape
            self.model.topology(int(nx), int(ny))

        # -- commit: nothing below can fail on user input
        cfg = self._config
        layers = self._layers.place_many(lo, hi)
        z0_all = np.minimum(layers * cfg.thickness, 0.5 * (cfg.depth - cfg.lift))
        cell = np.minimum(size[:, 0] / (shapes[:, 1] - 1), size[:, 1] / (shapes[:, 0] - 1))  # shortest cell side, m
        shapes = np.column_stack([shapes, cfg.substep_counts(size, shapes.max(axis=1) - 1, cell)])  # (k, 3): + substeps
        keys, first, which = np.unique(shapes, axis=0, return_index=True, return_inverse=True)
        new: list[Flier | None] = [None] * k
        for g in np.argsort(first):  # one upload per grid shape, in order of first use
            idx = np.nonzero(which.ravel() == g)[0]
            key = (int(keys[g, 0]), int(keys[g, 1]), int(keys[g, 2]))
            gm, slots = self._commit_group(key, tex, size[idx], center[idx], angle[idx], z0_all[idx], layers[idx],
                                           [image_list[i] for i in idx], idx)
            for i, slot in zip(idx, slots):
                new[i] = gm.slots[slot]
            if not pin_owner.size:
                self._refresh_anchors(key, slots)
        self._next_id += k
        if pin_owner.size:
            self._add_pins([new[i] for i in pin_owner], pin_uv)
        return new

    def _group(self, key):
        """The model group ``key`` = (ny, nx, substeps), made with its state and control if new."""
        gm = self.model.groups.get(key)
        if gm is None:
            gm = self.model.add_group(key)
            self.state.add_group(gm, carries(gm.h, max(self.size), self._config.precision),
                                 self._config.crease_angle > 0.0 and crease_count(gm.topology) > 0)
            self.control.add_group(gm, self._config.long_range)
        return gm

    def _reserve(self, key, k: int):
        """``k`` free slots of group ``key``, its arrays grown where they are too few."""
        gm = self._group(key)
        if len(gm.free) < k:
            capacity = max(2 * gm.capacity, gm.capacity + k)
            gm.grow(capacity)
            self.state.groups[key].grow(capacity)
            self.control.groups[key].grow(capacity)
            self.model.version += 1
        return gm, np.asarray(gm.take_slots(k), dtype=np.int32)

    def _commit_group(self, key, tex, size, center, angle, z0, layers, images, order):
        """Write validated fliers of grid and substep count ``key`` = (ny, nx, substeps) into its
        group; ``order[i]`` is their index in the caller's batch (their id offset). Returns
        ``(group model, slots)``."""
        ny, nx, substeps = key
        gm, slots = self._reserve(key, len(size))
        gs, gc = self.state.groups[key], self.control.groups[key]
        k = len(size)
        cfg = self._config
        dx, dy = size[:, 0] / (nx - 1), size[:, 1] / (ny - 1)
        dt = gm.np_dtype
        pos_in = grid.rest_positions_batch(nx, ny, size, center, angle, z0).astype(dt)  # (P, k, 3)
        inv_in = (1.0 / (cfg.grammage * np.outer(gm.mass_weights, dx * dy))).astype(dt)
        rest_in = gm.rest_data(dx, dy).astype(dt)
        cell_in = grid.rest_lengths(dx, dy)[:3].astype(dt)  # width, height and diagonal, as the rest lengths
        gm.base_inv_mass[:, slots] = inv_in
        gc.hold_count[:, slots] = 0
        gc.pin_count[:, slots] = 0
        gm.rest_host[:, slots] = rest_in
        gm.cell_host[:, slots] = cell_in
        gm.z_floor_host[slots] = z0
        d = self.device
        slots_d = wp.array(slots, dtype=int, device=d)
        wp.launch(edit.write_fliers, dim=(gm.n, k), device=d,
                  inputs=[slots_d, wp.array(pos_in, dtype=gm.vec3, device=d), wp.array(inv_in, dtype=gm.scalar, device=d)],
                  outputs=[gs.pos, gs.prev, gm.inv_mass])
        if gs.carried:  # a slot reused: nothing of the last flier's rounding
            wp.launch(edit.fill_slots, dim=(gm.n, k), device=d, inputs=[slots_d, gm.vec3()], outputs=[gs.carry])
        wp.launch(edit.write_columns, dim=k, device=d,
                  inputs=[slots_d, wp.array(gm.hinge_data(dx, dy).astype(dt), dtype=gm.scalar, device=d)],
                  outputs=[gm.hinge])
        if gs.creasing:  # a slot reused: none of the last flier's creases
            wp.launch(edit.fill_slots, dim=(gs.creases.shape[0], k), device=d, inputs=[slots_d, gm.scalar(0.0)],
                      outputs=[gs.creases])
            wp.launch(edit.fill_slots, dim=(gm.n, k), device=d, inputs=[slots_d, gm.vec3()], outputs=[gs.crease_force])
            wp.launch(edit.fill_slot_values, dim=k, device=d, inputs=[slots_d, 0], outputs=[gs.creased])
        wp.launch(edit.write_flier_params, dim=k, device=d,
                  inputs=[slots_d, wp.array(rest_in, dtype=gm.scalar, device=d),
                          wp.array(cell_in, dtype=gm.scalar, device=d), wp.array(z0.astype(dt), dtype=gm.scalar, device=d),
                          wp.array(np.ones(k, dtype=np.int32), dtype=int, device=d), cfg.restore_schedule[0]],
                  outputs=[gm.rest, gm.cell, gm.z_floor, gs.active, gs.rest_frames, gs.health, gs.strained])
        ids = (self._next_id + np.asarray(order)).tolist()
        sizes, centers, angles = size.tolist(), center.tolist(), angle.tolist()
        layer_list, slot_list = layers.tolist(), slots.tolist()
        for i in range(k):  # plain Python values: numpy scalars would cost more than the flier
            f = Flier(self, ids[i], (ny, nx), tuple(sizes[i]), tex, tuple(centers[i]), angles[i], images[i], layer_list[i],
                      key, slot_list[i])
            gm.slots[f.slot] = f
            self._fliers[f.id] = f
        gm.count += k
        self.model.version += 1
        return gm, slots

    def set_image(self, flier: Flier, image) -> None:
        """Give ``flier`` a new picture (a file path or a uint8 array (H, W[, 3 or 4]), row 0 at the
        top; None for a plain colour), as a live page's texture refreshes. The physics does not
        change; renders and USD recordings show the new picture from now on."""
        self._check_flier(flier)
        image = _check_image(image)
        if isinstance(image, np.ndarray):
            image.flags.writeable = False  # recordings keep a reference to each version
        flier.image = image
        flier.image_version += 1

    def remove_flier(self, flier: Flier) -> None:
        """Remove a flier, with its pins and the grabs holding it."""
        self._check_flier(flier)
        for g in [g for g in self._grabs if g.flier is flier]:
            self._drop_grab(g, restore=False)
        for p in [p for p in self._pins if p.flier is flier]:
            p._alive = False
            self._pins.remove(p)
        gm, gs, _, slot = self._parts(flier)
        d = self.device
        sl = wp.array([slot], dtype=int, device=d)
        wp.launch(edit.write_flier_params, dim=1, device=d,
                  inputs=[sl, wp.zeros((gm.rest.shape[0], 1), dtype=gm.scalar, device=d),
                          wp.zeros((3, 1), dtype=gm.scalar, device=d), wp.zeros(1, dtype=gm.scalar, device=d),
                          wp.zeros(1, dtype=int, device=d), 1],
                  outputs=[gm.rest, gm.cell, gm.z_floor, gs.active, gs.rest_frames, gs.health, gs.strained])
        gm.slots[slot] = None
        gm.free.append(slot)
        gm.count -= 1
        self.model.version += 1
        flier._alive = False
        del self._fliers[flier.id]

    # ----------------------------------------------------------------------------- pins
    def pin(self, flier: Flier, uv: Sequence[float]) -> Pin:
        """Pin ``flier`` to the board at texture coordinate ``uv``: the nearest particle is fixed
        to the board where it is. Returns the pin's handle."""
        self._check_flier(flier)
        uv = _check_uv(uv)
        ny, nx = flier.shape
        p = round(uv[1] * (ny - 1)) * nx + round(uv[0] * (nx - 1))
        if any(p in g.particles for g in self._grabs if g.flier is flier):
            raise ValueError(f"uv {uv} of {flier!r} is held by a grab; release it before pinning there")
        return self._add_pins([flier], np.array([uv]))[0]

    def _add_pins(self, fliers: list[Flier], uvs: np.ndarray) -> list[Pin]:
        """Pin ``fliers[k]`` at ``uvs[k]`` (validated), one launch per grid shape."""
        pins = []
        by_group: dict = {}
        for k, f in enumerate(fliers):
            by_group.setdefault(f.key, []).append(k)
        for key, ks in by_group.items():
            gm, gc = self.model.groups[key], self.control.groups[key]
            ny, nx = gm.ny, gm.nx
            uv = uvs[ks]
            r = np.rint(uv[:, 1] * (ny - 1)).astype(np.int32)
            c = np.rint(uv[:, 0] * (nx - 1)).astype(np.int32)
            p = r * nx + c
            slots = np.array([fliers[k].slot for k in ks], dtype=np.int32)
            np.add.at(gc.pin_count, (p, slots), 1)
            np.add.at(gc.hold_count, (p, slots), 1)
            self._set_kinematic(key, slots, p, np.zeros(len(ks)), press=True)
            self._wake_slots(key, slots)
            uv_list, r_list, c_list = uv.tolist(), r.tolist(), c.tolist()
            for j, k in enumerate(ks):
                pins.append(Pin(self, fliers[k], tuple(uv_list[j]), (r_list[j], c_list[j])))
        self._pins.extend(pins)
        return pins

    def unpin(self, pin: Pin) -> None:
        """Remove a pushpin; its particle is free again unless another pin or a grab holds it."""
        self._check_handle(pin, Pin, "pin")
        gm, _, gc, slot = self._parts(pin.flier)
        r, c = pin.particle
        p = r * pin.flier.shape[1] + c
        gc.pin_count[p, slot] -= 1
        gc.hold_count[p, slot] -= 1
        if gc.hold_count[p, slot] == 0:
            self._set_kinematic(pin.flier.key, [slot], [p], [gm.base_inv_mass[p, slot]], press=False)
        self._wake_slots(pin.flier.key, [slot])
        pin._alive = False
        self._pins.remove(pin)

    def _refresh_anchors(self, key, slots) -> None:
        """Long-range anchors of fliers in ``slots``: their first MAX_ATTACH held particles."""
        gc = self.control.groups[key]
        if not gc.long_range:
            return
        from .kernels.constraints import MAX_ATTACH

        slots = np.unique(np.asarray(slots, dtype=np.int32))
        cols = np.full((MAX_ATTACH, len(slots)), -1, dtype=np.int32)
        for k, slot in enumerate(slots):
            held = np.nonzero(gc.hold_count[:, slot] > 0)[0][:MAX_ATTACH]
            cols[: len(held), k] = held
        if np.array_equal(gc.attach_host[:, slots], cols):
            return
        gc.attach_host[:, slots] = cols
        d = self.device
        wp.launch(edit.write_columns, dim=len(slots), device=d,
                  inputs=[wp.array(slots, dtype=int, device=d), wp.array(cols, dtype=int, device=d)],
                  outputs=[gc.attach])

    def _set_kinematic(self, key, slots, particles, inv_masses, *, press: bool) -> None:
        """Particles' inverse masses (0: held) written in place, at rest (``press``: onto the board)."""
        self._refresh_anchors(key, slots)
        gm, gs = self.model.groups[key], self.state.groups[key]
        d = self.device
        k = len(slots)
        wp.launch(grab_kernels.set_kinematic, dim=k, device=d,
                  inputs=[wp.array(np.asarray(slots, dtype=np.int32), dtype=int, device=d),
                          wp.array(np.asarray(particles, dtype=np.int32), dtype=int, device=d),
                          wp.array(np.asarray(inv_masses, dtype=gm.np_dtype), dtype=gm.scalar, device=d),
                          wp.array(np.full(k, int(press), dtype=np.int32), dtype=int, device=d),
                          gm.z_floor],
                  outputs=[gm.inv_mass, gs.pos, gs.prev])

    # ----------------------------------------------------------------------------- touch
    def pick(self, point: Sequence[float]) -> Hit | None:
        """The topmost flier under board point ``(x, y)`` (m), by casting a ray from the viewer
        along -z against every flier's current triangles; None when nothing is there."""
        x, y = self._check_point(point)
        best = None
        d = self.device
        for key, gm in self.model.groups.items():
            if gm.count == 0:
                continue
            gs = self.state.groups[key]
            # broad phase on the device: only the fliers whose boxes hold the point come back
            under = wp.empty(gm.capacity, dtype=int, device=d)
            wp.launch(edit.fliers_under_point, dim=gm.capacity, inputs=[x, y, gs.active, gs.pos, under], device=d)
            cand = np.nonzero(under.numpy())[0]
            if cand.size == 0:
                continue
            tris = gm.topology.triangles
            uvs = grid.uv_grid(gm.nx, gm.ny).reshape(-1, 2)
            out = wp.empty(gm.n, dtype=gm.vec3, device=d)
            for slot in cand.tolist():
                wp.launch(edit.gather_flier, dim=gm.n, inputs=[slot, gs.pos, out], device=d)
                hit = _ray_down(out.numpy(), tris, uvs, x, y)
                if hit is None:
                    continue
                flier = gm.slots[slot]
                rank = (hit[1][2], flier.layer, flier.id)
                if best is None or rank > best[0]:
                    best = (rank, flier, hit)
        if best is None:
            return None
        _, flier, (uv, point3, side) = best
        return Hit(flier, uv, point3, side)

    def grab(self, point: Sequence[float]) -> Grab | None:
        """Touch the board at ``(x, y)`` (m) and hold the topmost flier there.

        The particles of that flier within ``config.grab_radius`` of the touch (at least the
        closest one) follow the finger: their inverse mass and velocity are zero and they are
        lifted by ``config.lift``. Pinned particles are not grabbed. Returns None when there is
        no flier under the point, or only pinned particles near it.
        """
        point = self._check_point(point)
        hit = self.pick(point)
        if hit is None:
            return None
        flier = hit.flier
        gm, _, gc, slot = self._parts(flier)
        pos = self.positions(flier).reshape(-1, 3)
        free = gc.pin_count[:, slot] == 0
        taken = np.zeros(gm.n, dtype=bool)
        for g in self._grabs:
            if g.flier is flier:
                taken[g.particles] = True
        free &= ~taken
        if not free.any():
            return None
        dist = np.hypot(pos[:, 0] - hit.point[0], pos[:, 1] - hit.point[1])
        dist[~free] = np.inf
        chosen = np.nonzero(dist <= self._config.grab_radius)[0]
        if chosen.size == 0:
            chosen = np.array([int(np.argmin(dist))])
        chosen = chosen.astype(np.int32)
        offsets = pos[chosen, :2] - np.array(point, dtype=np.float32)
        gc.hold_count[chosen, slot] += 1
        self._set_kinematic(flier.key, [slot] * len(chosen), chosen, np.zeros(len(chosen)), press=False)
        g = Grab(self, flier, chosen, offsets, point)
        self._hold_slot(flier.key, slot, True)
        self._grabs.append(g)
        self._update_held(flier.key)
        return g

    def move_grab(self, grab: Grab, point: Sequence[float]) -> None:
        """Move a grabbing finger to board point ``(x, y)``, m. Points off the board are clamped
        to its edge. Only the control's buffers change: a captured frame replays the move."""
        self._check_handle(grab, Grab, "grab")
        point = self._check_point(point)
        grab.point = (min(max(point[0], 0.0), self.size[0]), min(max(point[1], 0.0), self.size[1]))
        self._update_held(grab.flier.key)

    def release(self, grab: Grab) -> None:
        """Let go: the held particles get their mass back, at rest, and the flier swings free."""
        self._check_handle(grab, Grab, "grab")
        self._drop_grab(grab, restore=True)

    def _drop_grab(self, grab: Grab, *, restore: bool) -> None:
        gm, _, gc, slot = self._parts(grab.flier)
        key = grab.flier.key
        gc.hold_count[grab.particles, slot] -= 1
        if restore:
            free = grab.particles[gc.hold_count[grab.particles, slot] == 0]
            if free.size:
                self._set_kinematic(key, [slot] * len(free), free, gm.base_inv_mass[free, slot], press=False)
        grab._alive = False
        self._grabs.remove(grab)
        if not any(g.flier is grab.flier for g in self._grabs):
            self._hold_slot(key, slot, False)
        self._update_held(key)

    def _update_held(self, key) -> None:
        """Write the grabbed particles of group ``key`` and their targets into its grab buffer."""
        gm, gc = self.model.groups[key], self.control.groups[key]
        grabs = [g for g in self._grabs if g.flier.key == key]
        slots, parts, targets = [np.zeros(0, np.int32)], [np.zeros(0, np.int32)], [np.zeros((0, 3))]
        cfg = self._config
        held = {}  # flier id -> the other fingers' targets placed so far: (particles, xyz)
        for g in grabs:
            slot = g.flier.slot
            z = min(gm.z_floor_host[slot] + cfg.lift * g.lifted, cfg.depth)
            # the held particles keep their formation: a finger dragged off the board stops the
            # paper at the edge (clipping each particle would squash it flat against the frame)
            size = np.asarray(self.size, dtype=np.float64)
            lo, hi = -g.offsets.min(axis=0), size - g.offsets.max(axis=0)
            point = np.clip(np.asarray(g.point, dtype=np.float64), lo, hi)
            if cfg.model == "paper":  # paper does not stretch: the finger holds it where it is taut
                anchors = [(np.array([p.particle[0] * g.flier.shape[1] + p.particle[1]]), np.array([p.point]))
                           for p in self._pins if p.flier is g.flier] + held.get(g.flier.id, [])
                point = _within_reach(point, g, z, anchors, gm)
            g.held = (float(point[0]), float(point[1]))
            xy = np.clip(point + g.offsets, 0.0, size)
            held.setdefault(g.flier.id, []).append((g.particles, np.column_stack([xy, np.full(len(xy), z)])))
            slots.append(np.full(len(g.particles), slot, dtype=np.int32))
            parts.append(g.particles)
            targets.append(np.column_stack([xy, np.full(len(g.particles), z)]))
        if not grabs and not gc.grabbed:
            return
        if gc.set_grabs(np.concatenate(slots), np.concatenate(parts), np.concatenate(targets)):
            self.control.version += 1  # the group's hold launch joins the frame, or its buffer grew

    def play(self, script, *, pin_radius: float = 0.01, settle: float = 0.0) -> list[dict]:
        """Play a gesture script (:mod:`warpboard.gestures`: a list of Touch events or their dicts,
        or a JSON file's path) from the board's current frame. Each event is applied at the first
        frame boundary at or after its time; ``settle`` s are stepped after the last one. A pin-tool
        tap within ``pin_radius`` m of a pushpin removes it. Fingers still down at the end keep
        holding. Returns one log entry per event (its frame and what it touched)."""
        from . import gestures

        if isinstance(script, (str, os.PathLike)):
            script = gestures.load_script(script)
        return gestures.play(self, script, pin_radius=pin_radius, settle=settle)

    def render(self, width: int = 800, **options):
        """A picture of the board as the viewer sees it: (height, width, 3) uint8 RGB, ray cast on
        the board's device. Options as :func:`warpboard.render.render`."""
        from .render import render

        return render(self, width, **options)

    # ----------------------------------------------------------------------------- sleep
    def wake(self, flier: Flier | None = None) -> None:
        """Wake ``flier`` (or every flier when None) if it is asleep; see ``SimConfig.sleep_speed``.
        Grabs, pins, unpins and wind wake the fliers they touch by themselves."""
        if flier is not None:
            self._check_flier(flier)
            self._wake_slots(flier.key, [flier.slot])
            return
        for key, gm in self.model.groups.items():
            if gm.count:
                gs = self.state.groups[key]
                wp.launch(sleep_kernels.wake_all, dim=gm.capacity, inputs=[gs.active, gs.rest_frames], device=self.device)

    def status(self, flier: Flier) -> str:
        """What the step does with ``flier``: "awake", "asleep" (skipped until woken), "held" (a
        finger holds it; it never sleeps) or "restoring" (put back into its shape,
        kernels/restore.py)."""
        self._check_flier(flier)
        gs = self.state.groups[flier.key]
        return STATUS[int(gs.active[flier.slot:flier.slot + 1].numpy()[0])]

    def is_asleep(self, flier: Flier) -> bool:
        """Whether ``flier`` is asleep (skipped by the step until something wakes it)."""
        return self.status(flier) == "asleep"

    @property
    def asleep_count(self) -> int:
        """How many fliers are asleep."""
        return sum(int(np.count_nonzero(self.state.groups[k].active.numpy() == int(sleep_kernels.ASLEEP)))
                   for k, g in self.model.groups.items() if g.count)

    def _wake_slots(self, key, slots) -> None:
        gs = self.state.groups[key]
        wp.launch(sleep_kernels.wake_fliers, dim=len(slots), device=self.device,
                  inputs=[wp.array(np.asarray(slots, dtype=np.int32), dtype=int, device=self.device)],
                  outputs=[gs.active, gs.rest_frames])

    def _hold_slot(self, key, slot: int, held: bool) -> None:
        gs = self.state.groups[key]
        wp.launch(sleep_kernels.hold_fliers, dim=1, device=self.device,
                  inputs=[wp.array([slot], dtype=int, device=self.device), int(held)],
                  outputs=[gs.active, gs.rest_frames])

    # ----------------------------------------------------------------------------- wind
    def set_wind(self, wind: Wind | None) -> None:
        """Change the wind (None: no air, and no wind work in the kernels; ``Wind.still``: still
        air). A wind that moves wakes every flier; still air wakes none. From one wind to another
        only the control's buffer changes: a captured frame replays it."""
        if wind is not None and not isinstance(wind, Wind):
            raise TypeError(f"wind must be a Wind or None, got {type(wind).__name__}")
        self.control.set_wind(wind)
        self._config = dataclasses.replace(self._config, wind=wind)
        if self._config.moving_air:
            self.wake()

    # ----------------------------------------------------------------------------- stepping
    def step(self, frames: int = 1, *, progress: bool | None = None) -> None:
        """Advance the simulation by ``frames`` frames of ``config.dt`` seconds each.

        A frame is one step launch per group (plus the fingers' hold, the shape checks, the
        clock and, in wind, the air's impulse for the tiled design): ``board.solver``. On CUDA
        devices the frame is captured once as a CUDA graph and replayed until the scene's layout
        changes (a flier added or removed, the air switched on or off); grabs, pins and winds
        only write device buffers.

        ``progress``: show a progress bar (tqdm); None shows one for runs of PROGRESS_FRAMES
        frames or more unless the environment sets WARPBOARD_PROGRESS=0.
        """
        frames = check_real("frames", frames, low=0, integer=True)
        if frames == 0:
            return
        if _wants_progress(progress, frames):
            from tqdm.auto import tqdm

            chunk = max(1, frames // 100)
            with tqdm(total=frames, unit="frame", desc="warpboard") as bar:
                done = 0
                while done < frames:
                    n = min(chunk, frames - done)
                    self.step(n, progress=False)
                    done += n
                    bar.update(n)
            return
        collide = self._config.collisions
        if collide and self._collider is None:  # the collision stage reads back between frames
            from .collisions import Collider

            self._collider = Collider(self)
        for _ in range(frames):
            rising = [g for g in self._grabs if g.lifted < 1.0]
            if rising:  # fingers still lifting the paper: their targets rise, written in place
                for g in rising:
                    g.lifted = min(1.0, g.lifted + self._config.dt / LIFT_TIME)
                for key in {g.flier.key for g in rising}:
                    self._update_held(key)
            if collide:
                self._collider.begin()
            self.solver.step(self.model, self.state, self.control, self._config.dt)
            if collide:
                self._collider.finish()
                if self._collider.retry:  # its motion collided: again, with contacts (Collider.finish)
                    self.solver.step(self.model, self.state, self.control, self._config.dt)
                    self._collider.finish()
                if self._grabs:
                    self._slip_held_back()
            self.frame += 1
            self.time = self.frame * self._config.dt

    def _slip_held_back(self) -> None:
        """After a frame with collisions: a finger lets go of paper that the fail-safe held back
        from where it holds it by more than its reach (``grab_radius``, at least MIN_SLIP, m), or
        that the fail-safe held back (impact zones, particles sent back) leaving the flier
        stretched by more than SLIP_STRETCH, as a finger slides off paper that other paper
        blocks. Held on, its glide toward a target ever further ahead collided again in every
        substep and sent the whole flier back to its start: the lower sheet of
        ``scenes.stack_drag``, its finger 28 cm ahead, stayed frozen 16-50 % stretched until the
        finger let go (CPU, 2026-12-21)."""
        reach = max(self._config.grab_radius, MIN_SLIP)
        size = np.asarray(self.size, dtype=np.float64)
        where = {g.flier.id: self.positions(g.flier).reshape(-1, 3) for g in self._grabs}  # one read a flier
        held_back = self._collider.held_back_fliers()
        for g in list(self._grabs):
            xy = where[g.flier.id][g.particles, :2].astype(np.float64)
            want = np.clip(np.asarray(g.held, dtype=np.float64) + g.offsets, 0.0, size)
            far = np.hypot(xy[:, 0] - want[:, 0], xy[:, 1] - want[:, 1]).max() > reach
            if far or (self._collider.flier_index(g.flier) in held_back
                       and flier_stretch(self, g.flier, positions=where[g.flier.id])["max"] > SLIP_STRETCH):
                g.slipped = True
                self._drop_grab(g, restore=True)

    @property
    def collision_stats(self) -> dict:
        """Of the last frame with ``config.collisions``, over its fail-safe checks: the most
        fliers that took part (``active``) and rounds of the continuous check in one, and the
        particles moved with impact zones (``zoned``), sent back to their start (``stopped``)
        and pushed apart (``pushed``)."""
        if self._collider is None:
            return {"active": 0, "rounds": 0, "stopped": 0, "pushed": 0, "zoned": 0}
        return self._collider.stats

    # ----------------------------------------------------------------------------- read back
    def positions(self, flier: Flier) -> np.ndarray:
        """Current particle positions of ``flier``, shape ``(ny, nx, 3)``, m, in the board's precision
        (float32 unless ``config.precision`` says otherwise).

        ``positions(f)[r, c]`` is the particle at texture coordinate (c / (nx-1), r / (ny-1)).
        """
        self._check_flier(flier)
        gm, gs, _, slot = self._parts(flier)
        out = wp.empty(gm.n, dtype=gm.vec3, device=self.device)
        wp.launch(edit.gather_flier, dim=gm.n, inputs=[slot, gs.pos, out], device=self.device)
        return out.numpy().reshape(gm.ny, gm.nx, 3)

    def velocities(self, flier: Flier) -> np.ndarray:
        """Particle velocities of ``flier`` over the last substep, shape ``(ny, nx, 3)``, m/s."""
        self._check_flier(flier)
        gm, gs, _, slot = self._parts(flier)
        pos = gs.pos.numpy()[:, slot]
        prev = gs.prev.numpy()[:, slot]
        return ((pos - prev) / gm.h).reshape(gm.ny, gm.nx, 3)

    def masses(self, flier: Flier) -> np.ndarray:
        """Particle masses of ``flier`` (ignoring pins and grabs), shape ``(ny, nx)``, kg."""
        self._check_flier(flier)
        gm = self.model.groups[flier.key]
        return (1.0 / gm.base_inv_mass[:, flier.slot].astype(np.float64)).reshape(gm.ny, gm.nx)

    def set_positions(self, flier: Flier, positions, previous=None) -> None:
        """Put ``flier``'s particles at ``positions`` ((ny, nx, 3) m), with previous positions
        ``previous`` (the same shape; its velocity is their difference over the substep ``h``), or
        at rest where None. Pinned and grabbed particles move too (their holds stay). The flier is
        woken."""
        self._check_flier(flier)
        gm, gs, _, slot = self._parts(flier)
        shape = (gm.ny, gm.nx, 3)
        arrays = []
        for name, value in (("positions", positions), ("previous", positions if previous is None else previous)):
            try:
                a = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise TypeError(f"{name} must be an array of shape {shape}, got {type(value).__name__}") from None
            if a.shape != shape:
                raise ValueError(f"{name} must have shape {shape} for {flier!r}, got {a.shape}")
            if not np.isfinite(a).all():
                raise ValueError(f"{name} must be finite, got {a[~np.isfinite(a)][:3]} among them")
            arrays.append(a.reshape(-1, 3).astype(gm.np_dtype))
        pos, prev = gs.pos.numpy(), gs.prev.numpy()
        pos[:, slot], prev[:, slot] = arrays
        gs.pos.assign(pos)
        gs.prev.assign(prev)
        for pin in self._pins:
            if pin.flier is flier:
                pin._point = None  # its particle moved: read where it holds the paper again
        self._wake_slots(flier.key, [slot])

    def group_positions(self):
        """Yield ``(group, slots, pos, prev)`` per group that holds fliers: its
        :class:`~warpboard.model.GroupModel`, the slots of its fliers (k,), and host copies of their
        positions and previous positions, (particles, k, 3) m. ``group.slots[slot]`` is the
        flier in a slot."""
        for key, gm in self.model.groups.items():
            if gm.count == 0:
                continue
            slots = gm.active_slots()
            gs = self.state.groups[key]
            yield gm, slots, gs.pos.numpy()[:, slots], gs.prev.numpy()[:, slots]


#: m: the least reach of a finger (Grab.slipped); paper held back further from it slips off
MIN_SLIP = 0.01
#: a finger also slides off paper that the fail-safe held back in the frame (impact zones, sent
#: back) where that left the flier stretched by more than this: no finger's grip pulls paper 3 %
#: longer (the lower sheet of ``scenes.stack_drag`` tore to 20 % at worst before it slid off by
#: its reach alone, CPU, 2026-12-21)
SLIP_STRETCH = 0.03
#: seconds a finger takes to lift the paper by ``SimConfig.lift`` (the paper model): a lift in
#: one frame jerks the paper next to the finger by the whole lift in a frame
LIFT_TIME = 0.1


def _within_reach(point, grab, z, anchors, group) -> np.ndarray:
    """The finger point (x, y) nearest to ``point`` at which every particle the grab holds (at its
    offset from the finger, lifted to ``z``) is within its rest distance, across the flat sheet, of
    every anchor (the flier's pins and its other fingers' particles: ``(particles, xyz)`` pairs):
    the paper between a finger and a pin cannot stretch, so a finger pulled beyond that reach
    holds the paper where it is taut (:func:`nearest_in_discs`)."""
    if not anchors:
        return point
    nx = grab.flier.shape[1]
    cell = group.cell_host[:2, grab.flier.slot].astype(np.float64)
    rows, cols = grab.particles // nx, grab.particles % nx
    centres, radii = [], []
    for parts, xyz in anchors:
        ar, ac = parts // nx, parts % nx
        rest = np.hypot((cols[:, None] - ac[None]) * cell[0], (rows[:, None] - ar[None]) * cell[1])  # (grabbed, anchors)
        dz = z - xyz[:, 2]
        r2 = rest * rest - dz[None] ** 2
        centres.append((xyz[None, :, :2] - grab.offsets[:, None, :]).reshape(-1, 2))
        radii.append(np.sqrt(np.maximum(r2, 0.0)).reshape(-1))
    return nearest_in_discs(point, np.concatenate(centres), np.concatenate(radii))


def nearest_in_discs(point, centres, radii) -> np.ndarray:
    """The point of the intersection of the discs (``centres`` (k, 2), ``radii`` (k,), m) nearest
    to ``point`` (2,), exactly: ``point`` itself when every disc holds it, else a point of one
    disc's circle or a corner where two circles cross, one of them a circle that ``point`` is
    outside of (at the nearest point, some disc that it touches does not hold ``point``, or the
    step toward ``point`` would stay inside). Where the discs have no common point, the candidate
    that is least outside any of them. (Alternating projections creep into a corner where two
    circles cross at a shallow angle: after 64 rounds a finger pulled 1 cm below an A4 sheet's
    corner held it 4.6 mm in from it, and pressed the bottom row 2 % short.)"""
    p = np.asarray(point, dtype=np.float64)
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    slack = r * 1e-9 + 1e-12  # float64 rounding of a point on a circle

    def outside(q):  # (m, 2) -> how far each point is outside the discs at worst, m
        return (np.linalg.norm(q[:, None, :] - c[None], axis=2) - (r + slack)[None]).max(axis=1)

    d = np.linalg.norm(p - c, axis=1)
    if (d <= r + slack).all():
        return p
    out = np.nonzero(d > r + slack)[0]
    u = (p - c) / np.maximum(d, 1e-300)[:, None]
    cands = [c + u * r[:, None]]  # the nearest point of each circle
    i = np.repeat(out, len(c))
    j = np.tile(np.arange(len(c)), len(out))
    i, j = i[i != j], j[i != j]
    dc = c[j] - c[i]
    L = np.linalg.norm(dc, axis=1)
    ok = (L > 0.0) & (L <= r[i] + r[j]) & (L >= np.abs(r[i] - r[j]))
    i, j, dc, L = i[ok], j[ok], dc[ok], L[ok]
    a = (r[i] ** 2 - r[j] ** 2 + L * L) / (2.0 * L)  # along the line of centres, from c_i
    h = np.sqrt(np.maximum(r[i] ** 2 - a * a, 0.0))
    e = dc / L[:, None]
    base = c[i] + e * a[:, None]
    perp = np.column_stack([-e[:, 1], e[:, 0]]) * h[:, None]
    cands += [base + perp, base - perp]
    q = np.concatenate(cands)
    bad = outside(q)
    fit = bad <= 0.0
    if fit.any():
        q = q[fit]
        return q[np.argmin(np.linalg.norm(q - p, axis=1))]
    return q[np.argmin(bad)]


def _check_families(families, config) -> tuple:
    """``families`` as a tuple of ConstraintFamily records fit for ``config``, or a TypeError /
    ValueError naming what is wrong."""
    if isinstance(families, (str, bytes, ConstraintFamily)):
        raise TypeError(f"families must be a sequence of ConstraintFamily, got {families!r}")
    try:
        out = tuple(families)
    except TypeError:
        raise TypeError(f"families must be a sequence of ConstraintFamily, got {families!r}") from None
    for fam in out:
        if not isinstance(fam, ConstraintFamily):
            raise TypeError(f"families must hold ConstraintFamily records, got {fam!r}")
    names = [f.name for f in out]
    if len(set(names)) != len(names):
        raise ValueError(f"families must have distinct names, got {names}")
    if config.solver == "jacobi" and any(f.compliance > 0.0 for f in out):
        raise ValueError("XPBD compliance needs a Gauss-Seidel solver, got solver='jacobi' and families with compliance")
    return out


def _ray_down(pos: np.ndarray, tris: np.ndarray, uvs: np.ndarray, x: float, y: float):
    """Cast a ray along -z through (x, y) at the triangles of one flier (``pos`` (P, 3)).

    Returns ``(uv, point, side)`` of the highest hit, or None. Computed in float64.
    """
    pos = np.asarray(pos, dtype=np.float64)
    a, b, c = pos[tris[:, 0]], pos[tris[:, 1]], pos[tris[:, 2]]
    e1 = b[:, :2] - a[:, :2]
    e2 = c[:, :2] - a[:, :2]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(det) > 1e-14
    safe = np.where(ok, det, 1.0)
    px, py = x - a[:, 0], y - a[:, 1]
    l1 = (px * e2[:, 1] - py * e2[:, 0]) / safe
    l2 = (e1[:, 0] * py - e1[:, 1] * px) / safe
    l0 = 1.0 - l1 - l2
    eps = -1e-7
    inside = ok & (l0 >= eps) & (l1 >= eps) & (l2 >= eps)
    if not inside.any():
        return None
    z = l0 * a[:, 2] + l1 * b[:, 2] + l2 * c[:, 2]
    z = np.where(inside, z, -np.inf)
    t = int(np.argmax(z))
    w = np.array([l0[t], l1[t], l2[t]])
    uv = w @ uvs[tris[t]]
    side = _FRONT if det[t] > 0 else _BACK
    return (float(uv[0]), float(uv[1])), (float(x), float(y), float(z[t])), side
