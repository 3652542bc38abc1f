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
def write_flier_params(
    slots: wp.array(dtype=int),
    rest_in: wp.array2d(dtype=Any),
    z_floor_in: wp.array(dtype=Any),
    active_in: wp.array(dtype=int),
    rest: wp.array2d(dtype=Any),
    z_floor: wp.array(dtype=Any),
    active: wp.array(dtype=int),
):
    """Write per-flier data into slots: rest lengths (KIND_COUNT, k), stacking height, activity."""
    k = wp.tid()
    f = slots[k]
    for c in range(rest_in.shape[0]):
        rest[c, f] = rest_in[c, k]
    z_floor[f] = z_floor_in[k]
    active[f] = active_in[k]


@wp.kernel
def gather_flier(slot: int, pos: wp.array2d(dtype=Any), out: wp.array(dtype=Any)):
    """Copy the particles of the flier in ``slot`` into ``out`` (P,)."""
    p = wp.tid()
    out[p] = pos[p, slot]


@wp.kernel
def write_columns(slots: wp.array(dtype=int), values: wp.array2d(dtype=int), out: wp.array2d(dtype=int)):
    """``out[:, slots[k]] = values[:, k]`` for an int array of shape (rows, flier slots)."""
    k = wp.tid()
    f = slots[k]
    for r in range(values.shape[0]):
        out[r, f] = values[r, k]
