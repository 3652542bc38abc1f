# One frame of every flier as a launch per stage, one thread per particle or per constraint of
# every flier at once: Verlet (thread per particle), the frame's impact (thread per flier,
# board_contact.frame_impact_funcs), then for each sweep one launch per colour
# group (thread per constraint of that colour, of every flier; no two constraints of a colour
# share a particle) and the board contact (thread per particle). The frame is captured as a CUDA
# graph like any other, but its launch count grows with the substeps, sweeps and colours:
# substeps x (2 + sweeps x (colours + 1)), 162 for a 7x7 grid at the default 3 x 4.
#
# It is the third design of issue 5, kept for the benchmark's comparison: every launch reads and
# writes its particles in memory, so a frame moves the flier through DRAM once per colour group
# of every sweep. Same operations in the same order as the generic kernel in colour order (bit
# for bit on the CPU); float32 Gauss-Seidel by colour (XPBD too) without long-range attachments; a scene
# asks for it with ``SimConfig(kernel="split", solver="colored")``.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .board_contact import IMPACT_DEPTH, board_contact_func, frame_impact_funcs, frame_impact_stage
from .constraints import constraint_projector, xpbd_constraint_projector
from .integrate import verlet_integrator
from .sleep import AWAKE, HELD, sleep_stage

_contact = board_contact_func(wp.float32)
_reach, _impact_shift, _ = frame_impact_funcs(wp.float32)
_stop_flier = frame_impact_stage(wp.float32)
_project_xpbd = xpbd_constraint_projector(wp.float32)


@wp.func
def stepped(state: int):
    """Whether a flier of this slot state is stepped (awake or held)."""
    return state == AWAKE or state == HELD


@functools.cache
def verlet_kernel(carried: bool):
    """``verlet_particles``: one Verlet step of every particle of every stepped flier (thread
    per particle); ``carried``: the compensated step, each particle's carry in and out (cached)."""
    verlet = verlet_integrator(wp.float32, carried)

    @wp.kernel(module="unique", enable_backward=False)
    def verlet_particles(
        damp: float,
        accel_h2: wp.vec3,
        max_move: float,
        active: wp.array(dtype=int),
        inv_mass: wp.array2d(dtype=float),
        pos: wp.array2d(dtype=wp.vec3),
        prev: wp.array2d(dtype=wp.vec3),
        carry: wp.array2d(dtype=wp.vec3),
    ):
        p, f = wp.tid()
        if stepped(active[f]):
            verlet(p, f, damp, accel_h2, max_move, inv_mass, pos, prev, carry)

    return verlet_particles


@wp.kernel(enable_backward=False)
def frame_impacts(
    bounds: wp.vec3,
    rest: wp.array2d(dtype=float),
    active: wp.array(dtype=int),
    inv_mass: wp.array2d(dtype=float),
    pos: wp.array2d(dtype=wp.vec3),
    prev: wp.array2d(dtype=wp.vec3),
):
    """A flier that hit the frame deeper than IMPACT_DEPTH of a cell stops as a whole (thread per
    flier, after the Verlet launch; board_contact.py)."""
    f = wp.tid()
    if stepped(active[f]):
        n = pos.shape[0]
        reach = wp.vec4(-1.0e30)
        for p in range(n):
            reach = _reach(pos[p, f], inv_mass[p, f], bounds, reach)
        shift = _impact_shift(reach, float(IMPACT_DEPTH) * wp.min(rest[0, f], rest[1, f]))
        _stop_flier(f, n, shift, inv_mass, pos, prev)


@wp.kernel(enable_backward=False)
def contact_particles(
    z_floor: wp.array(dtype=float),
    bounds: wp.vec3,
    friction: float,
    active: wp.array(dtype=int),
    pos: wp.array2d(dtype=wp.vec3),
    prev: wp.array2d(dtype=wp.vec3),
):
    """Board contact of every particle of every stepped flier (thread per particle)."""
    p, f = wp.tid()
    if stepped(active[f]):
        pos[p, f] = _contact(pos[p, f], prev[p, f], z_floor[f], bounds, friction)


@functools.cache
def project_colour_kernel(exact_sqrt: bool):
    """The projection of one colour group of every flier, thread per constraint (cached)."""
    project = constraint_projector(exact_sqrt, wp.float32)

    @wp.kernel(module="unique", enable_backward=False)
    def project_colour(
        start: int,
        con_i: wp.array(dtype=int),
        con_j: wp.array(dtype=int),
        con_kind: wp.array(dtype=int),
        rest: wp.array2d(dtype=float),
        active: wp.array(dtype=int),
        inv_mass: wp.array2d(dtype=float),
        pos: wp.array2d(dtype=wp.vec3),
    ):
        k, f = wp.tid()
        if stepped(active[f]):
            c = start + k
            project(con_i[c], con_j[c], f, rest[con_kind[c], f], inv_mass, pos)

    return project_colour


@wp.kernel(enable_backward=False)
def project_colour_xpbd(
    start: int,
    con_i: wp.array(dtype=int),
    con_j: wp.array(dtype=int),
    con_kind: wp.array(dtype=int),
    rest: wp.array2d(dtype=float),
    compliance_h2: wp.vec2,
    active: wp.array(dtype=int),
    inv_mass: wp.array2d(dtype=float),
    pos: wp.array2d(dtype=wp.vec3),
    lam: wp.array2d(dtype=float),
):
    """The XPBD projection of one colour group of every flier, thread per constraint; ``lam``
    (the multipliers, constraint by flier) is zeroed at each substep's start."""
    k, f = wp.tid()
    if stepped(active[f]):
        _project_xpbd(start + k, f, con_i, con_j, con_kind, rest, compliance_h2, inv_mass, pos, lam)


_settle = sleep_stage(wp.float32)


@wp.kernel(enable_backward=False)
def settle_fliers(
    n: int,
    sleep_move2: float,
    sleep_frames: int,
    active: wp.array(dtype=int),
    rest_frames: wp.array(dtype=int),
    pos: wp.array2d(dtype=wp.vec3),
    prev: wp.array2d(dtype=wp.vec3),
):
    """The fused kernels' sleep stage, thread per flier."""
    f = wp.tid()
    if active[f] == AWAKE:
        _settle(f, n, sleep_move2, sleep_frames, active, rest_frames, pos, prev)


def supports(nx: int, ny: int, config) -> bool:
    """Whether a group of ``nx * ny`` fliers under ``config`` can use the split design."""
    return config.precision == "float32" and config.solver == "colored" and not config.long_range
