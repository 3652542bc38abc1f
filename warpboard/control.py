"""The control: the inputs of the step, in fixed-capacity device buffers that are written in place,
so that a frame captured as a CUDA graph replays them as they change (a finger dragging a flier,
the wind turning) without being captured again.

- the air: a steady velocity and gusts (``wind``), the same for every group;
- per group (:class:`GroupControl`): the particles held by fingers and their targets, the
  long-range anchors of pins and fingers, and the pin and hold counts on the host.

``version`` counts the changes that a captured frame cannot follow: the air switched on or off,
or between still and moving (kernels are specialised for each), a group's first grab (its hold
launch joins the frame), a grab buffer grown.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .config import Wind
from .kernels.constraints import MAX_ATTACH
from .kernels.types import group_structs, vec_types
from .kernels.wind import GUST_MODES
from .model import GroupModel, _grown

#: grabbed particles a group's buffer holds at first (it doubles when a grab needs more)
GRAB_CAPACITY = 64


def wind_values(wind: Wind | None) -> np.ndarray:
    """The ``wind`` buffer's rows, (2 + 3 GUST_MODES, 4) float64: (v0, gust amplitude), (0.5 rho
    C_d, 0, 0, 0), then the seeded gust waves (kx, ky, omega, phase) (kernels/wind.py)."""
    out = np.zeros((2 + 3 * GUST_MODES, 4))
    if wind is None:
        return out
    rng = np.random.default_rng(wind.seed)
    m = 3 * GUST_MODES
    theta = rng.uniform(0.0, 2.0 * np.pi, m)
    k = 2.0 * np.pi / (wind.gust_length * rng.uniform(0.7, 1.4, m))
    omega = 2.0 * np.pi / (wind.gust_period * rng.uniform(0.7, 1.4, m))
    phase = rng.uniform(0.0, 2.0 * np.pi, m)
    v0 = np.asarray(wind.velocity, dtype=np.float64)
    out[0, :3] = v0
    out[0, 3] = np.linalg.norm(v0) * wind.gust
    out[1, 0] = 0.5 * wind.air_density * wind.drag
    out[2:] = np.stack([k * np.cos(theta), k * np.sin(theta), omega, phase], axis=1)
    return out


class GroupControl:
    """The inputs of one group.

    Attributes:
        grab_slot, grab_particle, grab_target: device buffers of ``grab_capacity`` entries, the
            slot and particle of each held particle and where its finger puts it (m); slot -1
            for an unused entry. ``grabbed``: whether the group has held anything yet (its hold
            launch is in the frame from then on).
        attach: (MAX_ATTACH, slots) long-range anchors, -1 for none (long_range only; else (1, 1)).
        hold_count, pin_count: (particles, slots) pins and fingers on each particle (host).
    """

    def __init__(self, model: GroupModel, long_range: bool):
        d = model.device
        self.model = model
        self.long_range = long_range
        self.attach = wp.full((MAX_ATTACH, 0) if long_range else (1, 1), -1, dtype=int, device=d)
        self.attach_host = np.zeros((MAX_ATTACH, 0), dtype=np.int32)
        self.hold_count = np.zeros((model.n, 0), dtype=np.int32)
        self.pin_count = np.zeros((model.n, 0), dtype=np.int32)
        self.grabbed = False
        self.grab_capacity = 0
        self.capacity = 0
        self.grow(model.capacity)

    def grow(self, capacity: int) -> None:
        old = self.capacity
        if capacity <= old:
            return
        if self.long_range:
            self.attach = _grown(self.attach, capacity, fill=-1)

        def pad(a, fill=0):
            out = np.full(a.shape[:-1] + (capacity,), fill, dtype=a.dtype)
            out[..., :old] = a
            return out

        self.attach_host = pad(self.attach_host, -1)
        self.hold_count, self.pin_count = pad(self.hold_count), pad(self.pin_count)
        self.capacity = capacity

    def set_grabs(self, slots: np.ndarray, particles: np.ndarray, targets: np.ndarray) -> bool:
        """Write the held particles (``slots``, ``particles`` (k,), ``targets`` (k, 3) m) into the
        buffers in place; True when the buffers had to be made or grown (the frame changes)."""
        k = len(slots)
        changed = False
        if k > self.grab_capacity or not self.grabbed:
            cap = max(GRAB_CAPACITY, self.grab_capacity)
            while cap < k:
                cap *= 2
            d = self.model.device
            self.grab_slot = wp.full(cap, -1, dtype=int, device=d)
            self.grab_particle = wp.zeros(cap, dtype=int, device=d)
            self.grab_target = wp.zeros(cap, dtype=self.model.vec3, device=d)
            self.grab_capacity = cap
            self.grabbed = True
            changed = True
        s = np.full(self.grab_capacity, -1, dtype=np.int32)
        p = np.zeros(self.grab_capacity, dtype=np.int32)
        t = np.zeros((self.grab_capacity, 3), dtype=self.model.np_dtype)
        s[:k], p[:k], t[:k] = slots, particles, targets
        self.grab_slot.assign(s)
        self.grab_particle.assign(p)
        self.grab_target.assign(t)
        return changed


class Control:
    """The board's inputs: ``wind`` (the air's buffer, see :func:`wind_values`), ``air`` (the Wind
    it holds, or None: no air) and a :class:`GroupControl` per group (``groups``)."""

    def __init__(self, wind: Wind | None, scalar, device):
        _, _, vec4 = vec_types(scalar)
        self.device = device
        self.np_dtype = np.float64 if scalar == wp.float64 else np.float32
        self.wind = wp.zeros(2 + 3 * GUST_MODES, dtype=vec4, device=device)
        self.air: Wind | None = None
        self.groups: dict[tuple[int, int, int], GroupControl] = {}
        self.version = 0
        self.contacts = None  # the collision stage's arrays the sweeps read (set_contacts)
        self.set_wind(wind)

    def set_wind(self, wind: Wind | None) -> None:
        """The air from now on, written into the buffer in place."""
        if (wind is None) != (self.air is None) or (wind is not None and wind.still != self.air.still):
            self.version += 1
        self.air = wind
        self.wind.assign(wind_values(wind).astype(self.np_dtype))

    def add_group(self, model: GroupModel, long_range: bool) -> GroupControl:
        group = self.groups[model.key] = GroupControl(model, long_range)
        return group

    def set_contacts(self, contacts) -> None:
        """The collision stage's arrays (:class:`warpboard.collisions.Contacts`, or None) that the
        sweeps' paper-paper contacts read; their contents change every frame in place."""
        self.contacts = contacts
        self.version += 1

    def struct(self, key, scalar):
        c = group_structs(scalar)[2]()
        c.wind = self.wind
        c.attach = self.groups[key].attach
        k = self.contacts
        if k is None:
            if not hasattr(self, "_no_contacts"):
                d, one = self.device, wp.full(1, -1, dtype=int, device=self.device)
                self._no_contacts = (one, wp.zeros(1, dtype=wp.vec3i, device=d), wp.zeros(1, dtype=wp.vec3d, device=d),
                                     wp.zeros(1, dtype=wp.float64, device=d), wp.full(1, -1, dtype=wp.vec2i, device=d),
                                     wp.full((1, 8), -1, dtype=int, device=d))
            i, v3i, v3d, w, v2, i2 = self._no_contacts
            c.gid, c.near, c.vstart, c.tri_flier, c.estart, c.edge_flier, c.tstart, c.vert_flier = i, i, i, i, i, i, i, i
            c.self_cand, c.face_cand = i, i
            c.cand, c.tris, c.obst_x, c.obst_q, c.obst_w, c.edges, c.ecand, c.rcand, c.flier_z = i2, v3i, v3d, v3d, w, v2, i2, i2, w
        else:
            c.gid = k.gid[key]
            c.near, c.vstart, c.cand, c.tris, c.tri_flier = k.near, k.vstart, k.cand, k.tris, k.tri_flier
            c.self_cand, c.face_cand = k.self_cand, k.face_cand
            c.estart, c.edges, c.edge_flier, c.ecand = k.estart, k.edges, k.edge_flier, k.ecand
            c.tstart, c.rcand, c.vert_flier, c.flier_z = k.tstart, k.rcand, k.vert_flier, k.flier_z
            c.obst_x, c.obst_q, c.obst_w = k.x, k.q, k.w
        return c
