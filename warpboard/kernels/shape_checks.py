# Stage: the shape checks after the step, thread per flier slot, one launch per grid shape and
# frame whatever the design: the buckle of paper come to rest turned over or crushed flat
# (sleep.py), then the shape restore (restore.py: tangled or crushed paper put back into its
# shape), whose check so measures the frame as it ends. (In the other order a strip that its
# pins held turned over was relaxed by the sweeps to 4.95 % RMS, checked under the 5 % limit,
# then lifted by the buckle to 5.9 %, every frame, for ever: benchmarks/RESULTS.md, section 4.)
# Each is compiled in only where the scene uses it (restore_strain > 0 without a wind that moves;
# sleeping), so a scene with neither has no launch at all; with both, one launch instead of two
# reads every slot's state word once a frame (a sleeping board's whole cost).
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .restore import CAP_SHARE, restore_stage
from .sleep import buckle_stage
from .types import vec_types


@functools.cache
def shape_check_kernel(scalar, restoring: bool, buckling: bool):
    """``check_shapes`` for ``scalar`` precision with the restore and the buckle compiled in or
    out (cached)."""
    if not (restoring or buckling):
        raise ValueError("a shape check kernel needs the restore, the buckle or both")
    _, vec3, _ = vec_types(scalar)
    check_restore = restore_stage(scalar)
    buckle_flier = buckle_stage(scalar)

    @wp.kernel(module="unique", enable_backward=False)
    def check_shapes(
        # Model:
        nx: int,
        ny: int,
        con_i: wp.array(dtype=int),
        con_j: wp.array(dtype=int),
        con_kind: wp.array(dtype=int),
        rest: wp.array2d(dtype=scalar),
        z_floor: wp.array(dtype=scalar),
        bounds: vec3,
        # Restore schedule (SimConfig.restore_schedule):
        limit: scalar,
        cap_move2: scalar,
        check_frames: int,
        restore_frames: int,
        beta: scalar,
        # State in/out:
        active: wp.array(dtype=int),
        rest_frames: wp.array(dtype=int),
        health: wp.array(dtype=int),
        strained: wp.array(dtype=int),
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
        prev: wp.array2d(dtype=vec3),
    ):
        """The buckle check of slot ``f`` if it came to rest in this frame (the glass at
        ``bounds[2]``), then the restore's check (or the restore's frame)."""
        f = wp.tid()
        if wp.static(buckling):
            buckle_flier(f, nx, ny, con_i, con_j, con_kind, rest, z_floor, bounds[2], active, rest_frames, inv_mass,
                         pos, prev)
        if wp.static(restoring):
            check_restore(f, nx, ny, rest, z_floor, bounds, limit, cap_move2, check_frames, restore_frames, beta,
                          active, rest_frames, health, strained, inv_mass, pos, prev)

    return check_shapes


def launch_shape_checks(group, bounds, config, restoring: bool, buckling: bool, device) -> None:
    """Launch :func:`shape_check_kernel` over ``group``'s slots; nothing when neither is used."""
    if not (restoring or buckling):
        return
    check_frames, restore_frames, beta = config.restore_schedule
    s = group.scalar
    wp.launch(shape_check_kernel(s, restoring, buckling), dim=group.capacity, device=device,
              inputs=[group.nx, group.ny, group.con_i, group.con_j, group.con_kind, group.rest, group.z_floor, bounds,
                      s(config.restore_strain), s((CAP_SHARE * config.max_speed * group.h) ** 2), check_frames,
                      restore_frames, s(beta)],
              outputs=[group.active, group.rest_frames, group.health, group.strained, group.inv_mass, group.pos,
                       group.prev])
