# Writing fliers into, and reading them out of, a group's device arrays (particle-major,
# flier-minor: array[p, f] is particle p of the flier in slot f). Generic over precision.
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile


@wp.kernel
def write_fliers(
    slots: wp.array(dtype=int),
    pos_in: wp.array2d(dtype=Any),
    inv_mass_in: wp.array2d(dtype=Any),
    pos: wp.array2d(dtype=Any),
    prev: wp.array2d(dtype=Any),
    inv_mass: wp.array2d(dtype=Any),
):
    """Write new fliers' particles (at rest) into their slots. ``*_in`` have shape (P, k)."""
    p, k = wp.tid()
    f = slots[k]
    pos[p, f] = pos_in[p, k]
    prev[p, f] = pos_in[p, k]
    inv_mass[p, f] = inv_mass_in[p, k]


@wp.kernel
def fill_slots(slots: wp.array(dtype=int), value: Any, out: wp.array2d(dtype=Any)):
    """``out[p, slots[k]] = value`` for every particle ``p`` (a new flier's carry: zero)."""
    p, k = wp.tid()
    out[p, slots[k]] = value


@wp.kernel
def fill_slot_values(slots: wp.array(dtype=int), value: Any, out: wp.array(dtype=Any)):
    """``out[slots[k]] = value`` (a new flier's crease flag: none)."""
    out[slots[wp.tid()]] = value


@wp.kernel
def write_flier_params(
    slots: wp.array(dtype=int),
    rest_in: wp.array2d(dtype=Any),
    cell_in: wp.array2d(dtype=Any),
    z_floor_in: wp.array(dtype=Any),
    active_in: wp.array(dtype=int),
    stagger: int,
    rest: wp.array2d(dtype=Any),
    cell: wp.array2d(dtype=Any),
    z_floor: wp.array(dtype=Any),
    active: wp.array(dtype=int),
    rest_frames: wp.array(dtype=int),
    health: wp.array(dtype=int),
    strained: wp.array(dtype=int),
):
    """Write per-flier data into slots: rest data (rest rows, k), cell (3, k), stacking height, activity;
    the slot's rest count starts again, and its stretch-check count at ``slot % stagger`` (so
    that the fliers of a group take their checks in turn, kernels/restore.py)."""
    k = wp.tid()
    f = slots[k]
    for c in range(rest_in.shape[0]):
        rest[c, f] = rest_in[c, k]
    for c in range(cell_in.shape[0]):
        cell[c, f] = cell_in[c, k]
    z_floor[f] = z_floor_in[k]
    active[f] = active_in[k]
    rest_frames[f] = 0
    health[f] = f % stagger
    strained[f] = 0


@wp.kernel
def gather_flier(slot: int, pos: wp.array2d(dtype=Any), out: wp.array(dtype=Any)):
    """Copy the particles of the flier in ``slot`` into ``out`` (P,)."""
    p = wp.tid()
    out[p] = pos[p, slot]


@wp.kernel
def write_columns(slots: wp.array(dtype=int), values: wp.array2d(dtype=Any), out: wp.array2d(dtype=Any)):
    """``out[:, slots[k]] = values[:, k]`` for an array of shape (rows, flier slots)."""
    k = wp.tid()
    f = slots[k]
    for r in range(values.shape[0]):
        out[r, f] = values[r, k]


@wp.kernel
def fliers_under_point(x: float, y: float, active: wp.array(dtype=int), pos: wp.array2d(dtype=Any),
                       under: wp.array(dtype=int)):
    """``under[f] = 1`` where the flier in slot ``f`` exists and its bounding box (in x, y)
    holds the point: the broad phase of a pick, so that only those fliers are read back."""
    f = wp.tid()
    under[f] = 0
    if active[f] == 0:
        return
    p0 = pos[0, f]
    x0, x1, y0, y1 = p0[0], p0[0], p0[1], p0[1]
    for p in range(1, pos.shape[0]):
        q = pos[p, f]
        x0 = wp.min(x0, q[0])
        x1 = wp.max(x1, q[0])
        y0 = wp.min(y0, q[1])
        y1 = wp.max(y1, q[1])
    if float(x0) <= x and x <= float(x1) and float(y0) <= y and y <= float(y1):
        under[f] = 1
