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
from .types import group_structs


@functools.cache
def shape_check_kernel(scalar, restoring: bool, buckling: bool, one_way_shear: bool = False):
    """``check_shapes`` for ``scalar`` precision with the restore and the buckle compiled in or
    out (cached); ``one_way_shear``: the restore's strain counts the diagonals' stretch only (the
    paper model's, restore.restore_funcs)."""
    if not (restoring or buckling):
        raise ValueError("a shape check kernel needs the restore, the buckle or both")
    check_restore = restore_stage(scalar, one_way_shear)
    buckle_flier = buckle_stage(scalar)
    GroupModel, GroupState, _, _ = group_structs(scalar)

    @wp.kernel(module="unique", enable_backward=False)
    def check_shapes(
        m: GroupModel,
        s: GroupState,
        # Restore schedule (SimConfig.restore_schedule):
        limit: scalar,
        cap_move2: scalar,
        check_frames: int,
        restore_frames: int,
        beta: scalar,
    ):
        """The buckle check of slot ``f`` if it came to rest in this frame, then the restore's
        check (or the restore's frame)."""
        f = wp.tid()
        if wp.static(buckling):
            buckle_flier(f, m, s)
        if wp.static(restoring):
            check_restore(f, m.nx, m.ny, m.cell, m.z_floor, m.bounds, limit, cap_move2, check_frames, restore_frames,
                          beta, s.active, s.rest_frames, s.health, s.strained, m.inv_mass, s.pos, s.prev)

    return check_shapes


def launch_shape_checks(m, s, model, config, restoring: bool, buckling: bool) -> None:
    """Launch :func:`shape_check_kernel` over the slots of the group ``model`` (a GroupModel, its
    structs ``m`` and ``s``); nothing when neither check is used."""
    if not (restoring or buckling):
        return
    check_frames, restore_frames, beta = config.restore_schedule
    sc = model.scalar
    one_way = any(f.unilateral for f in model.topology.families)
    wp.launch(shape_check_kernel(sc, restoring, buckling, one_way), dim=model.capacity, device=model.device,
              inputs=[m, s, sc(config.restore_strain), sc((CAP_SHARE * config.max_speed * model.h) ** 2), check_frames,
                      restore_frames, sc(beta)])
