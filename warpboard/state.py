"""The state: what the step advances. A :class:`GroupState` per group of the model (the fliers of
one grid shape and substep count), particle-major and flier-minor (``pos[p, slot]``), and the
simulated time on the device (so that a captured frame advances it too).

Units: metres and seconds.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels.types import group_structs
from .model import GroupModel, _grown


def creasing_families(topology) -> tuple:
    """``((family index, arity, coefficients), ...)``: the linear families of ``topology`` that
    crease (ConstraintFamily.hinge), in its order."""
    return tuple((k, f.arity, f.coefficients) for k, f in enumerate(topology.families)
                 if f.linear and f.hinge is not None)


def crease_count(topology) -> int:
    """The constraints of the families that crease (:func:`creasing_families`), in all."""
    return sum(len(topology.index[k]) for k, _, _ in creasing_families(topology))


class GroupState:
    """Positions, previous positions and the per-flier counters of one group.

    Attributes (device arrays; slots along the last axis):
        pos, prev: (particles, slots) m; the velocity is ``(pos - prev) / h``.
        carry: (particles, slots) m, what rounding left out of each particle's last move, for a
            group that takes the compensated Verlet step (``carried``; else a (1, 1) stand-in).
        active: (slots,) slot state (kernels.sleep: EMPTY, AWAKE, ASLEEP, HELD, RESTORING).
        rest_frames, health, strained: (slots,) the sleep and shape-restore counters.
        creases: (creasing constraints, slots) each one's rest offset, rad; crease_force:
            (particles, slots) their force, N; creased: (slots,) whether a flier has a crease
            (kernels/crease.py), for a group whose paper creases (``creasing``; else (1, 1) and
            (1,) stand-ins).
    """

    def __init__(self, model: GroupModel, carried: bool, creasing: bool = False):
        self.carried = carried
        self.creasing = creasing
        d, vec3, n = model.device, model.vec3, model.n
        c = crease_count(model.topology)
        self.creases = wp.zeros((c, 0) if creasing else (1, 1), dtype=model.scalar, device=d)
        self.crease_force = wp.zeros((n, 0) if creasing else (1, 1), dtype=vec3, device=d)
        self.creased = wp.zeros(0 if creasing else 1, dtype=int, device=d)
        self.pos = wp.zeros((n, 0), dtype=vec3, device=d)
        self.prev = wp.zeros((n, 0), dtype=vec3, device=d)
        self.carry = wp.zeros((n, 0) if carried else (1, 1), dtype=vec3, device=d)
        self.active = wp.zeros(0, dtype=int, device=d)
        self.rest_frames = wp.zeros(0, dtype=int, device=d)
        self.health = wp.zeros(0, dtype=int, device=d)
        self.strained = wp.zeros(0, dtype=int, device=d)
        self.capacity = 0
        self.grow(model.capacity)

    def grow(self, capacity: int) -> None:
        if capacity <= self.capacity:
            return
        names = (["pos", "prev", "active", "rest_frames", "health", "strained"] + (["carry"] if self.carried else [])
                 + (["creases", "crease_force", "creased"] if self.creasing else []))
        for name in names:
            setattr(self, name, _grown(getattr(self, name), capacity))
        self.capacity = capacity

    def struct(self, clock: wp.array, scalar):
        s = group_structs(scalar)[1]()
        s.clock, s.active, s.rest_frames, s.health, s.strained = (clock, self.active, self.rest_frames, self.health,
                                                                  self.strained)
        s.pos, s.prev, s.carry = self.pos, self.prev, self.carry
        s.creased, s.crease_force = self.creased, self.crease_force
        return s


class State:
    """The board's state: ``groups`` (a :class:`GroupState` per key of the model's groups) and
    ``clock``, the simulated time on the device, s (shape (1,))."""

    def __init__(self, scalar, device):
        self.groups: dict[tuple[int, int, int], GroupState] = {}
        self.clock = wp.zeros(1, dtype=scalar, device=device)

    def add_group(self, model: GroupModel, carried: bool, creasing: bool = False) -> GroupState:
        group = self.groups[model.key] = GroupState(model, carried, creasing)
        return group

    def time(self) -> float:
        """The simulated time on the device, s (a read back)."""
        return float(np.asarray(self.clock.numpy())[0])
