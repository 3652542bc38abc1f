"""The public API: a :class:`Board` of paper fliers, their pushpins and the fingers grabbing them.

Coordinates are metres on the board: its plane is z = 0 with the lower-left corner at the
origin, x to the right, y up and z toward the viewer. Time is in seconds. A flier's texture
coordinates (u, v) run along its own x (left to right) and y (bottom to top), both in [0, 1].

Fliers of the same particle-grid shape live together in one group of device arrays, laid out
particle-major and flier-minor (``pos[p, slot]``) so that the threads of one warp, one flier
each, read neighbouring memory. Every frame runs one fused launch per group.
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
from .kernels import edit, grab as grab_kernels
from .kernels import shape_checks
from .kernels import sleep as sleep_kernels
from .kernels import step_split, step_tiled, step_unrolled
from .kernels.integrate import carries
from .kernels.step import MAX_ATTACH, StepFlags, advance_clock, step_kernel
from .kernels.types import scalar_type, vec_types
from .kernels.wind import GUST_MODES, wind_particles

MAX_TEXTURE_PX = 16384
#: the shortest side a flier may have, m (a 0.1 mm square of 80 g/m^2 paper is 8e-10 kg)
MIN_FLIER_SIZE = 1e-4
#: the most particles one flier's grid may have (one thread steps a flier in the generic kernel;
#: a 3 m x 1 cm strip is 101 x 2 particles, a 3 m x 0.1 mm one 10,001 x 2)
MAX_FLIER_PARTICLES = 65536
_FRONT, _BACK = "front", "back"
#: On CUDA, ``kernel="auto"`` runs the tiled kernel for groups of at most this many fliers where
#: the unrolled one applies too, and the unrolled one above. H100, 7x7 fliers in wind at the
#: seed's quality (2026-12-14, benchmarks/RESULTS.md, section 2): the unrolled kernel since its
#: branch-free sweep takes a flat 0.20-0.21 ms from 100 to 10,000 fliers; the tiled one takes
#: 0.079-0.087 ms at 1,000 and 0.365 ms at 10,000, about linear in the count, so the two cross
#: near 4,500. The crossing is interpolated, from runs of neighbouring commits.
AUTO_TILED_MAX_FLIERS = 4500


def _designs(nx: int, ny: int, config: SimConfig, cuda: bool, carried: bool = False) -> tuple[bool, bool, bool]:
    """Which step kernels a group of ``nx * ny`` fliers (``carried``: with the compensated Verlet
    step) may run: ``(unrolled, tiled, always tiled)``. ``kernel="auto"`` picks on CUDA only: the
    tiled kernel where the solver allows it (``solver="colored"``; always, where the unrolled
    kernel does not apply), else the unrolled one, else the generic one. (The tiled kernel runs
    grid order too, asked for with ``kernel="tiled"``: not yet timed on a card.) On the CPU,
    "auto" is the generic kernel."""
    auto = config.kernel == "auto" and cuda
    unrolled = (config.kernel == "unrolled" or auto) and step_unrolled.supports(nx, ny, config)
    tiled = ((config.kernel == "tiled" or (auto and config.solver == "colored"))
             and step_tiled.supports(nx, ny, config, carried))
    return unrolled, tiled, tiled and (config.kernel == "tiled" or not unrolled)


class Flier:
    """Handle of a flier on a board (returned by :meth:`Board.add_flier`).

    Attributes: ``id`` (int, unique on its board), ``shape`` ((ny, nx) particles), ``size``
    ((width, height) m), ``texture_size`` ((width, height) px), ``center`` ((x, y) m, as added),
    ``angle`` (rad, as added), ``image`` (path or array given at creation or by
    :meth:`Board.set_image`, or None), ``image_version`` (0 at creation, +1 per ``set_image``),
    ``layer`` (stacking order: higher is on top), ``alive`` (False once removed).
    """

    __slots__ = ("board", "id", "shape", "size", "texture_size", "center", "angle", "image", "image_version",
                 "layer", "_group", "_slot", "_alive")

    def __init__(self, board, fid, shape, size, texture_size, center, angle, image, layer, group, slot):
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
        self._group = group
        self._slot = slot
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
    """A pushpin holding particle ``particle = (row, col)`` of ``flier`` at texture coordinate ``uv``."""

    __slots__ = ("board", "flier", "uv", "particle", "_alive")

    def __init__(self, board, flier, uv, particle):
        self.board = board
        self.flier = flier
        self.uv = uv
        self.particle = particle
        self._alive = True

    @property
    def alive(self) -> bool:
        return self._alive

    def __repr__(self):
        return f"Pin(flier={self.flier.id}, uv={self.uv}, particle={self.particle})"


class Grab:
    """A finger holding particles of ``flier``; ``point`` is the finger's (x, y) on the board, m."""

    __slots__ = ("board", "flier", "particles", "offsets", "point", "_alive")

    def __init__(self, board, flier, particles, offsets, point):
        self.board = board
        self.flier = flier
        self.particles = particles  # flat particle indices, int32 array
        self.offsets = offsets  # (k, 2) particle xy minus finger xy at grab time, m
        self.point = point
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


class _FlierGroup:
    """Device arrays of all fliers of one grid shape (nx, ny) and substep count: the model and
    state of a group."""

    def __init__(self, nx: int, ny: int, device, config: SimConfig, substeps: int | None = None, capacity: int = 8,
                 extent: float = 1.0):
        substeps = config.substeps if substeps is None else substeps
        self.nx, self.ny = nx, ny
        self.key = (ny, nx, substeps)
        self.substeps = substeps  #: Verlet steps per frame (config.substeps, or more: SimConfig.substeps_for)
        self.h = config.dt / substeps  #: time of one substep, s
        #: compensated Verlet steps, the rounding of each move carried to the next (kernels/integrate.py)
        self.carried = carries(self.h, extent, config.precision)
        self.n = nx * ny
        self.device = device
        ci, cj, ck = grid.build_constraints(nx, ny)
        self.colored = config.solver == "colored"  #: constraints in colour order (else grid order)
        order = grid.colored_order(nx, ny) if self.colored else np.arange(len(ci))
        ci, cj, ck = ci[order], cj[order], ck[order]
        self.order = tuple(int(o) for o in order)
        self.unrolled, self.can_tile, self.always_tiled = _designs(nx, ny, config, wp.get_device(device).is_cuda,
                                                                   self.carried)
        self.split = config.kernel == "split" and step_split.supports(nx, ny, config)
        if self.split:  # colour groups of the colour-sorted constraint list: (start, count)
            counts = np.bincount(grid.constraint_colors(nx, ny))
            self.colour_groups = [(int(a), int(c)) for a, c in zip(np.cumsum(counts) - counts, counts)]
        if self.can_tile:
            self.lanes = step_tiled.lanes_for(nx, ny)
            self.slot_rows = wp.array(step_tiled.slot_table(nx, ny, self.lanes, self.colored), dtype=int,
                                      device=device)
        self.n_con = len(ci)
        self.scalar = scalar_type(config.precision)
        self.vec2, self.vec3, self.vec4 = vec_types(self.scalar)
        self.np_dtype = np.float64 if config.precision == "float64" else np.float32
        self.uses_jacobi = config.solver == "jacobi"
        self.uses_xpbd = config.xpbd
        self.uses_attach = config.long_range
        self.degree = wp.array(grid.particle_degree(nx, ny), dtype=self.scalar, device=device)
        self.con_i_np, self.con_j_np, self.con_kind_np = ci, cj, ck
        self.con_i = wp.array(ci, dtype=int, device=device)
        self.con_j = wp.array(cj, dtype=int, device=device)
        self.con_kind = wp.array(ck, dtype=int, device=device)
        self.mass_weights = grid.mass_weights(nx, ny)
        self.capacity = 0
        self.slots: list[Flier | None] = []
        self.free: list[int] = []
        self.count = 0
        # host mirrors of static per-flier data
        self.base_inv_mass = np.zeros((self.n, 0), dtype=np.float64)
        self.hold_count = np.zeros((self.n, 0), dtype=np.int32)  # pins + grabs on each particle
        self.pin_count = np.zeros((self.n, 0), dtype=np.int32)
        self.rest_np = np.zeros((grid.KIND_COUNT, 0), dtype=self.np_dtype)
        self.z_floor_np = np.zeros(0, dtype=self.np_dtype)
        self.attach_np = np.zeros((MAX_ATTACH, 0), dtype=np.int32)
        self._alloc(capacity)

    def _alloc(self, capacity: int) -> None:
        """(Re)allocate the device arrays for ``capacity`` slots, keeping existing fliers."""
        old = self.capacity
        d = self.device
        vec3, scalar = self.vec3, self.scalar
        new = {
            "pos": wp.zeros((self.n, capacity), dtype=vec3, device=d),
            "prev": wp.zeros((self.n, capacity), dtype=vec3, device=d),
            "inv_mass": wp.zeros((self.n, capacity), dtype=scalar, device=d),
            "rest": wp.zeros((grid.KIND_COUNT, capacity), dtype=scalar, device=d),
            "z_floor": wp.zeros(capacity, dtype=scalar, device=d),
            "active": wp.zeros(capacity, dtype=int, device=d),  # slot state: kernels.sleep.EMPTY, AWAKE, ...
            "rest_frames": wp.zeros(capacity, dtype=int, device=d),  # frames in a row the flier stayed still
            # frames since the last stretch check, or (< 0) of a restore: kernels.restore
            "health": wp.zeros(capacity, dtype=int, device=d),
            "strained": wp.zeros(capacity, dtype=int, device=d),  # stretch checks in a row over the limit
            # scratch and anchors only for the variants that use them; a (1, 1) stand-in otherwise
            "delta": wp.zeros((self.n, capacity) if self.uses_jacobi else (1, 1), dtype=vec3, device=d),
            # what rounding left out of each particle's last Verlet move, m (state, carried groups only)
            "carry": wp.zeros((self.n, capacity) if self.carried else (1, 1), dtype=vec3, device=d),
            "lam": wp.zeros((self.n_con, capacity) if self.uses_xpbd else (1, 1), dtype=scalar, device=d),
            "attach": wp.full((MAX_ATTACH, capacity) if self.uses_attach else (1, 1), -1, dtype=int, device=d),
        }
        if old:
            for name, arr in new.items():
                if arr.shape[-1] != capacity:
                    continue
                src = getattr(self, name).numpy()
                host = arr.numpy()
                cols = (slice(None),) * (arr.ndim - 1) + (slice(0, old),)  # the slot axis is the last Warp axis
                host[cols] = src
                arr.assign(host)
        for name, arr in new.items():
            setattr(self, name, arr)

        def pad(a, fill=0):
            out = np.full(a.shape[:-1] + (capacity,), fill, dtype=a.dtype)
            out[..., :old] = a
            return out

        self.base_inv_mass = pad(self.base_inv_mass)
        self.hold_count = pad(self.hold_count)
        self.pin_count = pad(self.pin_count)
        self.rest_np = pad(self.rest_np)
        self.z_floor_np = pad(self.z_floor_np)
        self.attach_np = pad(self.attach_np, -1)
        self.slots.extend([None] * (capacity - old))
        self.free.extend(range(capacity - 1, old - 1, -1))
        self.capacity = capacity

    @property
    def tiled(self) -> bool:
        """Whether the group's frame runs the tiled kernel (asked for, or "auto" on a board of few
        fliers: see _designs and AUTO_TILED_MAX_FLIERS)."""
        return self.can_tile and (self.always_tiled or self.count <= AUTO_TILED_MAX_FLIERS)

    def take_slots(self, k: int) -> list[int]:
        if len(self.free) < k:
            self._alloc(max(2 * self.capacity, self.capacity + k))
        return [self.free.pop() for _ in range(k)]

    def active_slots(self) -> np.ndarray:
        return np.array([s for s, f in enumerate(self.slots) if f is not None], dtype=np.int64)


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

    Every method validates its arguments first and raises a ValueError or TypeError naming the
    bad one, leaving the board unchanged.
    """

    def __init__(self, size: Sequence[float] = (2.0, 1.2), config: SimConfig | None = None, *, device=None):
        self.size = _check_pair("size", size, low=0.0, low_open=True)
        if config is None:
            config = SimConfig()
        if not isinstance(config, SimConfig):
            raise TypeError(f"config must be a SimConfig, got {type(config).__name__}")
        self._config = config
        self.device = wp.get_device(device)
        self.time = 0.0  #: simulated time, s
        self.frame = 0  #: frames stepped
        self._groups: dict[tuple[int, int, int], _FlierGroup] = {}  # (ny, nx, substeps) -> group
        self._fliers: dict[int, Flier] = {}
        self._next_id = 0
        self._pins: list[Pin] = []
        self._grabs: list[Grab] = []
        self._held: dict[tuple[int, int, int], tuple] = {}  # group key -> (slots, particles, targets) on device
        self._layers = _LayerMap(*self.size)
        self._wind_arrays = None
        self._set_wind_arrays(config.wind)
        self._clock = wp.zeros(1, dtype=scalar_type(config.precision), device=self.device)
        self._topology = 0  # bumped whenever fliers are added or removed
        self._collider = None  # paper-paper collisions (config.collisions), built on first use
        self._graph = None  # one captured frame on CUDA devices; None when it must be re-captured
        self.use_graph = self.device.is_cuda  #: replay frames as a captured CUDA graph

    def _invalidate(self) -> None:
        """Something the captured frame depends on changed: capture again on the next step."""
        self._graph = None

    # ----------------------------------------------------------------------------- properties
    @property
    def config(self) -> SimConfig:
        return self._config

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

        # -- commit: nothing below can fail on user input
        self._invalidate()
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
            group, slots = self._commit_group(key, tex, size[idx], center[idx], angle[idx], z0_all[idx], layers[idx],
                                              [image_list[i] for i in idx], idx)
            for i, slot in zip(idx, slots):
                new[i] = group.slots[slot]
            if not pin_owner.size:
                self._refresh_anchors(group, slots)
        self._next_id += k
        if pin_owner.size:
            self._add_pins([new[i] for i in pin_owner], pin_uv)
        return new

    def _commit_group(self, key, tex, size, center, angle, z0, layers, images, order):
        """Write validated fliers of grid and substep count ``key`` = (ny, nx, substeps) into its
        group; ``order[i]`` is their index in the caller's batch (their id offset). Returns
        ``(group, slots)``."""
        ny, nx, substeps = key
        group = self._groups.get(key)
        if group is None:
            group = self._groups[key] = _FlierGroup(nx, ny, self.device, self._config, substeps,
                                                    extent=max(self.size))
        k = len(size)
        slots = np.asarray(group.take_slots(k), dtype=np.int32)
        cfg = self._config
        dx, dy = size[:, 0] / (nx - 1), size[:, 1] / (ny - 1)
        dt = group.np_dtype
        pos_in = grid.rest_positions_batch(nx, ny, size, center, angle, z0).astype(dt)  # (P, k, 3)
        inv_in = (1.0 / (cfg.grammage * np.outer(group.mass_weights, dx * dy))).astype(dt)
        rest_in = grid.rest_lengths(dx, dy).astype(dt)
        group.base_inv_mass[:, slots] = inv_in
        group.hold_count[:, slots] = 0
        group.pin_count[:, slots] = 0
        group.rest_np[:, slots] = rest_in
        group.z_floor_np[slots] = z0
        d = self.device
        slots_d = wp.array(slots, dtype=int, device=d)
        wp.launch(edit.write_fliers, dim=(group.n, k), device=d,
                  inputs=[slots_d, wp.array(pos_in, dtype=group.vec3, device=d), wp.array(inv_in, dtype=group.scalar, device=d)],
                  outputs=[group.pos, group.prev, group.inv_mass])
        if group.carried:  # a slot reused: nothing of the last flier's rounding
            wp.launch(edit.fill_slots, dim=(group.n, k), device=d, inputs=[slots_d, group.vec3()], outputs=[group.carry])
        wp.launch(edit.write_flier_params, dim=k, device=d,
                  inputs=[slots_d, wp.array(rest_in, dtype=group.scalar, device=d),
                          wp.array(z0.astype(dt), dtype=group.scalar, device=d),
                          wp.array(np.ones(k, dtype=np.int32), dtype=int, device=d), cfg.restore_schedule[0]],
                  outputs=[group.rest, group.z_floor, group.active, group.rest_frames, group.health, group.strained])
        ids = (self._next_id + np.asarray(order)).tolist()
        sizes, centers, angles = size.tolist(), center.tolist(), angle.tolist()
        layer_list, slot_list = layers.tolist(), slots.tolist()
        for i in range(k):  # plain Python values: numpy scalars would cost more than the flier
            f = Flier(self, ids[i], (ny, nx), tuple(sizes[i]), tex, tuple(centers[i]), angles[i], images[i], layer_list[i],
                      group, slot_list[i])
            group.slots[f._slot] = f
            self._fliers[f.id] = f
        group.count += k
        self._topology += 1
        return group, slots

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
        self._invalidate()
        group, slot = flier._group, flier._slot
        d = self.device
        sl = wp.array([slot], dtype=int, device=d)
        wp.launch(edit.write_flier_params, dim=1, device=d,
                  inputs=[sl, wp.zeros((grid.KIND_COUNT, 1), dtype=group.scalar, device=d),
                          wp.zeros(1, dtype=group.scalar, device=d), wp.zeros(1, dtype=int, device=d), 1],
                  outputs=[group.rest, group.z_floor, group.active, group.rest_frames, group.health, group.strained])
        group.slots[slot] = None
        group.free.append(slot)
        group.count -= 1
        self._topology += 1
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
        by_group: dict[int, list[int]] = {}
        for k, f in enumerate(fliers):
            by_group.setdefault(id(f._group), []).append(k)
        for ks in by_group.values():
            group = fliers[ks[0]]._group
            ny, nx = group.ny, group.nx
            uv = uvs[ks]
            r = np.rint(uv[:, 1] * (ny - 1)).astype(np.int32)
            c = np.rint(uv[:, 0] * (nx - 1)).astype(np.int32)
            p = r * nx + c
            slots = np.array([fliers[k]._slot for k in ks], dtype=np.int32)
            np.add.at(group.pin_count, (p, slots), 1)
            np.add.at(group.hold_count, (p, slots), 1)
            self._set_kinematic(group, slots, p, np.zeros(len(ks)), press=True)
            self._wake_slots(group, slots)
            uv_list, r_list, c_list = uv.tolist(), r.tolist(), c.tolist()
            for j, k in enumerate(ks):
                pins.append(Pin(self, fliers[k], tuple(uv_list[j]), (r_list[j], c_list[j])))
        self._pins.extend(pins)
        return pins

    def unpin(self, pin: Pin) -> None:
        """Remove a pushpin; its particle is free again unless another pin or a grab holds it."""
        self._check_handle(pin, Pin, "pin")
        group, slot = pin.flier._group, pin.flier._slot
        r, c = pin.particle
        p = r * pin.flier.shape[1] + c
        group.pin_count[p, slot] -= 1
        group.hold_count[p, slot] -= 1
        if group.hold_count[p, slot] == 0:
            self._set_kinematic(group, [slot], [p], [group.base_inv_mass[p, slot]], press=False)
        self._wake_slots(group, [slot])
        pin._alive = False
        self._pins.remove(pin)

    def _refresh_anchors(self, group: _FlierGroup, slots) -> None:
        """Long-range anchors of fliers in ``slots``: their first MAX_ATTACH held particles."""
        if not group.uses_attach:
            return
        slots = np.unique(np.asarray(slots, dtype=np.int32))
        cols = np.full((MAX_ATTACH, len(slots)), -1, dtype=np.int32)
        for k, slot in enumerate(slots):
            held = np.nonzero(group.hold_count[:, slot] > 0)[0][:MAX_ATTACH]
            cols[: len(held), k] = held
        if np.array_equal(group.attach_np[:, slots], cols):
            return
        group.attach_np[:, slots] = cols
        d = self.device
        wp.launch(edit.write_columns, dim=len(slots), device=d,
                  inputs=[wp.array(slots, dtype=int, device=d), wp.array(cols, dtype=int, device=d)],
                  outputs=[group.attach])

    def _set_kinematic(self, group, slots, particles, inv_masses, *, press: bool) -> None:
        self._invalidate()
        self._refresh_anchors(group, slots)
        d = self.device
        k = len(slots)
        wp.launch(grab_kernels.set_kinematic, dim=k, device=d,
                  inputs=[wp.array(np.asarray(slots, dtype=np.int32), dtype=int, device=d),
                          wp.array(np.asarray(particles, dtype=np.int32), dtype=int, device=d),
                          wp.array(np.asarray(inv_masses, dtype=group.np_dtype), dtype=group.scalar, device=d),
                          wp.array(np.full(k, int(press), dtype=np.int32), dtype=int, device=d),
                          group.z_floor],
                  outputs=[group.inv_mass, group.pos, group.prev])

    # ----------------------------------------------------------------------------- touch
    def pick(self, point: Sequence[float]) -> Hit | None:
        """The topmost flier under board point ``(x, y)`` (m), by casting a ray from the viewer
        along -z against every flier's current triangles; None when nothing is there."""
        x, y = self._check_point(point)
        best = None
        d = self.device
        for group in self._groups.values():
            if group.count == 0:
                continue
            # broad phase on the device: only the fliers whose boxes hold the point come back
            under = wp.empty(group.capacity, dtype=int, device=d)
            wp.launch(edit.fliers_under_point, dim=group.capacity, inputs=[x, y, group.active, group.pos, under],
                      device=d)
            cand = np.nonzero(under.numpy())[0]
            if cand.size == 0:
                continue
            tris = grid.triangles(group.nx, group.ny)
            uvs = grid.uv_grid(group.nx, group.ny).reshape(-1, 2)
            out = wp.empty(group.n, dtype=group.vec3, device=d)
            for slot in cand.tolist():
                wp.launch(edit.gather_flier, dim=group.n, inputs=[slot, group.pos, out], device=d)
                hit = _ray_down(out.numpy(), tris, uvs, x, y)
                if hit is None:
                    continue
                flier = group.slots[slot]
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
        group, slot = flier._group, flier._slot
        pos = self.positions(flier).reshape(-1, 3)
        free = group.pin_count[:, slot] == 0
        taken = np.zeros(group.n, dtype=bool)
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
        group.hold_count[chosen, slot] += 1
        self._set_kinematic(group, [slot] * len(chosen), chosen, np.zeros(len(chosen)), press=False)
        g = Grab(self, flier, chosen, offsets, point)
        self._hold_slot(group, slot, True)
        self._grabs.append(g)
        self._update_held(group)
        return g

    def move_grab(self, grab: Grab, point: Sequence[float]) -> None:
        """Move a grabbing finger to board point ``(x, y)``, m. Points off the board are clamped
        to its edge."""
        self._check_handle(grab, Grab, "grab")
        point = self._check_point(point)
        grab.point = (min(max(point[0], 0.0), self.size[0]), min(max(point[1], 0.0), self.size[1]))
        self._update_held(grab.flier._group)

    def release(self, grab: Grab) -> None:
        """Let go: the held particles get their mass back, at rest, and the flier swings free."""
        self._check_handle(grab, Grab, "grab")
        self._drop_grab(grab, restore=True)

    def _drop_grab(self, grab: Grab, *, restore: bool) -> None:
        group, slot = grab.flier._group, grab.flier._slot
        group.hold_count[grab.particles, slot] -= 1
        if restore:
            free = grab.particles[group.hold_count[grab.particles, slot] == 0]
            if free.size:
                self._set_kinematic(group, [slot] * len(free), free, group.base_inv_mass[free, slot], press=False)
        grab._alive = False
        self._grabs.remove(grab)
        if not any(g.flier is grab.flier for g in self._grabs):
            self._hold_slot(group, slot, False)
        self._update_held(group)

    def _update_held(self, group: _FlierGroup) -> None:
        """Rebuild the device list of grabbed particles and their targets for ``group``."""
        self._invalidate()
        key = group.key
        grabs = [g for g in self._grabs if g.flier._group is group]
        if not grabs:
            self._held.pop(key, None)
            return
        slots, parts, targets = [], [], []
        cfg = self._config
        for g in grabs:
            slot = g.flier._slot
            z = min(group.z_floor_np[slot] + cfg.lift, cfg.depth)
            # the held particles keep their formation: a finger dragged off the board stops the
            # paper at the edge (clipping each particle would squash it flat against the frame)
            size = np.asarray(self.size, dtype=np.float64)
            lo, hi = -g.offsets.min(axis=0), size - g.offsets.max(axis=0)
            xy = np.clip(np.clip(np.asarray(g.point, dtype=np.float64), lo, hi) + g.offsets, 0.0, size)
            slots.append(np.full(len(g.particles), slot, dtype=np.int32))
            parts.append(g.particles)
            targets.append(np.column_stack([xy, np.full(len(g.particles), z)]))
        d = self.device
        self._held[key] = (
            wp.array(np.concatenate(slots), dtype=int, device=d),
            wp.array(np.concatenate(parts), dtype=int, device=d),
            wp.array(np.concatenate(targets).astype(group.np_dtype), dtype=group.vec3, device=d),
        )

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
            self._wake_slots(flier._group, [flier._slot])
            return
        for group in self._groups.values():
            if group.count:
                wp.launch(sleep_kernels.wake_all, dim=group.capacity, inputs=[group.active, group.rest_frames],
                          device=self.device)

    def is_asleep(self, flier: Flier) -> bool:
        """Whether ``flier`` is asleep (skipped by the step until something wakes it)."""
        self._check_flier(flier)
        return int(flier._group.active[flier._slot:flier._slot + 1].numpy()[0]) == int(sleep_kernels.ASLEEP)

    @property
    def asleep_count(self) -> int:
        """How many fliers are asleep."""
        return sum(int(np.count_nonzero(g.active.numpy() == int(sleep_kernels.ASLEEP)))
                   for g in self._groups.values() if g.count)

    def _wake_slots(self, group: _FlierGroup, slots) -> None:
        wp.launch(sleep_kernels.wake_fliers, dim=len(slots), device=self.device,
                  inputs=[wp.array(np.asarray(slots, dtype=np.int32), dtype=int, device=self.device)],
                  outputs=[group.active, group.rest_frames])

    def _hold_slot(self, group: _FlierGroup, slot: int, held: bool) -> None:
        wp.launch(sleep_kernels.hold_fliers, dim=1, device=self.device,
                  inputs=[wp.array([slot], dtype=int, device=self.device), int(held)],
                  outputs=[group.active, group.rest_frames])

    # ----------------------------------------------------------------------------- wind
    def set_wind(self, wind: Wind | None) -> None:
        """Change the wind (None: no air, and no wind work in the kernels; ``Wind.still``: still
        air). A wind that moves wakes every flier; still air wakes none."""
        if wind is not None and not isinstance(wind, Wind):
            raise TypeError(f"wind must be a Wind or None, got {type(wind).__name__}")
        self._invalidate()
        self._set_wind_arrays(wind)
        self._config = dataclasses.replace(self._config, wind=wind)
        if self._config.moving_air:
            self.wake()

    def _set_wind_arrays(self, wind: Wind | None) -> None:
        d = self.device
        _, vec3, vec4 = vec_types(scalar_type(self._config.precision))
        if wind is None:
            self._wind_arrays = (vec3(0.0, 0.0, 0.0), 0.0, 0.0, wp.zeros(3 * GUST_MODES, dtype=vec4, device=d))
            return
        rng = np.random.default_rng(wind.seed)
        m = 3 * GUST_MODES
        theta = rng.uniform(0.0, 2.0 * np.pi, m)
        k = 2.0 * np.pi / (wind.gust_length * rng.uniform(0.7, 1.4, m))
        omega = 2.0 * np.pi / (wind.gust_period * rng.uniform(0.7, 1.4, m))
        phase = rng.uniform(0.0, 2.0 * np.pi, m)
        modes = np.stack([k * np.cos(theta), k * np.sin(theta), omega, phase], axis=1)
        v0 = np.asarray(wind.velocity, dtype=np.float64)
        self._wind_arrays = (
            vec3(*v0),
            float(np.linalg.norm(v0) * wind.gust),
            0.5 * wind.air_density * wind.drag,
            wp.array(modes, dtype=vec4, device=d),
        )

    # ----------------------------------------------------------------------------- stepping
    def step(self, frames: int = 1, *, progress: bool | None = None) -> None:
        """Advance the simulation by ``frames`` frames of ``config.dt`` seconds each.

        A frame is one launch per grid shape (plus one for grabbed particles, one for the clock
        and, in wind, one for the wind's impulse where the kernel has no wind stage: the tiled
        one; the split design launches per stage and colour). On CUDA devices the frame is
        captured once as a CUDA graph and replayed until the scene changes (a flier, pin, grab or
        the wind).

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
        if self._config.collisions:  # the collision stage reads back between frames
            if self._collider is None:
                from .collisions import Collider

                self._collider = Collider(self)
            for _ in range(frames):
                self._collider.begin()
                self._run_frames(1)
                self._collider.finish()
            return
        self._run_frames(frames)

    @property
    def collision_stats(self) -> dict:
        """Of the last frame with ``config.collisions``: fliers that took part (``active``), rounds
        of the continuous check, particles stopped short of a contact (``stopped``) and pushed
        apart (``pushed``)."""
        if self._collider is None:
            return {"active": 0, "rounds": 0, "stopped": 0, "pushed": 0}
        return self._collider.stats

    def _run_frames(self, frames: int) -> None:
        if not self.use_graph:
            for _ in range(frames):
                self._launch_frame()
                self._tick()
            return
        if self._graph is None:
            self._launch_frame()  # uncaptured: loads the modules and advances this frame
            self._tick()
            frames -= 1
            with wp.ScopedCapture(self.device) as capture:
                self._launch_frame()
            self._graph = capture.graph
        for _ in range(frames):
            wp.capture_launch(self._graph)
            self._tick()

    def _tick(self) -> None:
        self.frame += 1
        self.time = self.frame * self._config.dt

    def _launch_frame(self) -> None:
        """Launch one frame of every group (device work only, so that it can be captured)."""
        cfg = self._config
        flags = StepFlags(
            has_wind=cfg.wind is not None,
            exact_sqrt=cfg.sqrt == "exact",
            jacobi=cfg.solver == "jacobi",
            xpbd=cfg.xpbd,
            long_range=cfg.long_range,
            sleeping=cfg.sleep_speed > 0.0 and not cfg.moving_air,
            precision=cfg.precision,
        )
        vec2, vec3, _ = vec_types(scalar_type(cfg.precision))
        g = cfg.gravity
        friction = cfg.friction
        sleep_frames = cfg.sleep_frames
        bounds = vec3(self.size[0], self.size[1], cfg.depth)
        v0, amp, coef, modes = self._wind_arrays
        for key, group in self._groups.items():
            if group.count == 0:
                continue
            h, substeps = group.h, group.substeps  # a slender or fine flier's group takes more substeps
            compliance_h2 = vec2(cfg.compliance / (h * h), cfg.bending_compliance / (h * h))
            accel_h2 = vec3(g[0] * h * h, g[1] * h * h, (g[2] - cfg.push) * h * h)
            damp = math.exp(-cfg.damping * h)
            max_move = cfg.max_speed * h
            sleep_move2 = (cfg.sleep_speed * h) ** 2
            held = self._held.get(key)
            if held is not None:
                grab_kernels.launch_hold(*held, group.pos, group.prev)
            if group.tiled:
                if flags.has_wind:  # the tiled kernel has no wind stage: the impulse goes first
                    self._launch_wind(group)
                n_pad = step_tiled.padded(group.n)
                wp.launch_tiled(
                    step_tiled.tiled_step_kernel(n_pad, flags.exact_sqrt, flags.sleeping,
                                                 step_tiled.lam_capacity(group.nx, group.ny, group.colored)
                                                 if flags.xpbd else 0,
                                                 group.carried),
                    dim=[group.capacity],
                    block_dim=group.lanes,
                    device=self.device,
                    inputs=[group.slot_rows, group.rest, group.z_floor, bounds, substeps, cfg.iterations, damp,
                            accel_h2, max_move, friction, compliance_h2, sleep_move2, sleep_frames],
                    outputs=[group.active, group.rest_frames, group.inv_mass, group.pos, group.prev, group.carry],
                )
                continue
            if group.split:
                self._launch_split(group, flags, damp, accel_h2, max_move, friction, compliance_h2, bounds, sleep_move2,
                                   sleep_frames)
                continue
            if group.unrolled:
                wp.launch(
                    step_unrolled.unrolled_step_kernel(group.nx, group.ny, group.order, flags.has_wind, flags.exact_sqrt,
                                                       flags.sleeping, (cfg.compliance > 0.0, cfg.bending_compliance > 0.0),
                                                       group.carried),
                    dim=group.capacity,
                    block_dim=step_unrolled.BLOCK_DIM,
                    device=self.device,
                    inputs=[group.rest, group.z_floor, bounds, substeps, cfg.iterations, h, damp, accel_h2, max_move, friction,
                            self._clock, v0, amp, coef, modes, compliance_h2, sleep_move2, sleep_frames],
                    outputs=[group.active, group.rest_frames, group.inv_mass, group.pos, group.prev, group.carry],
                )
                continue
            wp.launch(
                step_kernel(dataclasses.replace(flags, carried=group.carried)),
                dim=group.capacity,
                device=self.device,
                inputs=[group.nx, group.ny, group.con_i, group.con_j, group.con_kind, group.degree, group.rest,
                        group.z_floor, bounds, substeps, cfg.iterations, h, damp, accel_h2, max_move, friction,
                        cfg.relaxation, compliance_h2, self._clock, v0, amp, coef, modes, group.attach, sleep_move2,
                        sleep_frames],
                outputs=[group.active, group.rest_frames, group.inv_mass, group.pos, group.prev, group.carry, group.delta,
                         group.lam],
            )
        # fliers that came to rest squeezed flat on the board buckle out and stay awake; tangled
        # or crushed ones go back into their shape: one launch per grid shape for both
        restoring = cfg.restore_strain > 0.0 and not cfg.moving_air
        for group in self._groups.values():
            if group.count:
                shape_checks.launch_shape_checks(group, bounds, cfg, restoring, flags.sleeping, self.device)
        wp.launch(advance_clock, dim=1, inputs=[self._clock, self._clock.dtype(cfg.dt)], device=self.device)

    def _launch_wind(self, group) -> None:
        """The frame's wind impulse as a launch of its own, for the designs without a wind stage."""
        v0, amp, coef, modes = self._wind_arrays
        wp.launch(wind_particles, dim=(group.n, group.capacity), device=self.device,
                  inputs=[group.nx, group.ny, self._clock, group.h, group.substeps, v0, amp, coef, modes],
                  outputs=[group.active, group.inv_mass, group.pos, group.prev])

    def _launch_split(self, group, flags, damp, accel_h2, max_move, friction, compliance_h2, bounds, sleep_move2,
                      sleep_frames) -> None:
        """A frame of the split design (kernels/step_split.py): a launch per stage and colour group."""
        cfg, d, cap = self._config, self.device, group.capacity
        state = [group.active, group.inv_mass, group.pos, group.prev]
        if flags.has_wind:
            self._launch_wind(group)
        project = step_split.project_colour_kernel(flags.exact_sqrt)
        for _ in range(group.substeps):
            wp.launch(step_split.verlet_kernel(group.carried), dim=(group.n, cap), device=d,
                      inputs=[damp, accel_h2, max_move], outputs=state + [group.carry])
            wp.launch(step_split.frame_impacts, dim=cap, device=d, inputs=[bounds, group.rest],
                      outputs=[group.active, group.inv_mass, group.pos, group.prev])
            if flags.xpbd:
                group.lam.zero_()
            for _ in range(cfg.iterations):
                for start, count in group.colour_groups:
                    if flags.xpbd:
                        wp.launch(step_split.project_colour_xpbd, dim=(count, cap), device=d,
                                  inputs=[start, group.con_i, group.con_j, group.con_kind, group.rest, compliance_h2],
                                  outputs=[group.active, group.inv_mass, group.pos, group.lam])
                        continue
                    wp.launch(project, dim=(count, cap), device=d,
                              inputs=[start, group.con_i, group.con_j, group.con_kind, group.rest],
                              outputs=[group.active, group.inv_mass, group.pos])
                wp.launch(step_split.contact_particles, dim=(group.n, cap), device=d,
                          inputs=[group.z_floor, bounds, friction], outputs=[group.active, group.pos, group.prev])
        if flags.sleeping:
            wp.launch(step_split.settle_fliers, dim=cap, device=d, inputs=[group.n, sleep_move2, sleep_frames],
                      outputs=[group.active, group.rest_frames, group.pos, group.prev])

    # ----------------------------------------------------------------------------- read back
    def positions(self, flier: Flier) -> np.ndarray:
        """Current particle positions of ``flier``, shape ``(ny, nx, 3)``, m, in the board's precision
        (float32 unless ``config.precision`` says otherwise).

        ``positions(f)[r, c]`` is the particle at texture coordinate (c / (nx-1), r / (ny-1)).
        """
        self._check_flier(flier)
        group = flier._group
        out = wp.empty(group.n, dtype=group.vec3, device=self.device)
        wp.launch(edit.gather_flier, dim=group.n, inputs=[flier._slot, group.pos, out], device=self.device)
        return out.numpy().reshape(group.ny, group.nx, 3)

    def velocities(self, flier: Flier) -> np.ndarray:
        """Particle velocities of ``flier`` over the last substep, shape ``(ny, nx, 3)``, m/s."""
        self._check_flier(flier)
        group = flier._group
        pos = group.pos.numpy()[:, flier._slot]
        prev = group.prev.numpy()[:, flier._slot]
        return ((pos - prev) / group.h).reshape(group.ny, group.nx, 3)

    def masses(self, flier: Flier) -> np.ndarray:
        """Particle masses of ``flier`` (ignoring pins and grabs), shape ``(ny, nx)``, kg."""
        self._check_flier(flier)
        group = flier._group
        return (1.0 / group.base_inv_mass[:, flier._slot].astype(np.float64)).reshape(group.ny, group.nx)

    def _group_arrays(self):
        """Yield ``(group, slots, pos, prev)`` per non-empty group: host copies of active fliers,
        ``pos``/``prev`` of shape (P, k, 3)."""
        for group in self._groups.values():
            if group.count == 0:
                continue
            slots = group.active_slots()
            yield group, slots, group.pos.numpy()[:, slots], group.prev.numpy()[:, slots]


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
