# One frame of every flier of a grid shape, in one launch: one thread per flier runs all its
# substeps (wind once per frame, Verlet, the frame's impact, `iterations` sweeps of its
# constraints, board contact). The launch count per frame is one per grid shape, whatever the
# substep and iteration counts.
#
# Solver variants, each compiled only when a scene asks for it (cached kernel factory keyed by
# the flags, wp.static inside):
# - Gauss-Seidel in the group's constraint order (list order, or sorted by colour groups);
# - Jacobi: corrections accumulated from the positions at the start of the sweep, averaged by
#   each particle's constraint count and scaled by an over-relaxation factor omega
#   (Macklin et al. 2014, "Unified particle physics", sec. 4.2);
# - XPBD compliance (Macklin, Mueller, Chentanez 2016): Gauss-Seidel with a Lagrange multiplier
#   per constraint, reset each substep, giving an iteration-independent stiffness;
# - long-range attachments (Kim, Chentanez, Mueller 2012): after every sweep, each free
#   particle is kept within its rest distance of each pinned or grabbed particle, which removes
#   the stretch that Gauss-Seidel leaves next to pins;
# - the wind stage and the square-root mode;
# - the compensated Verlet step of fine substeps (integrate.py), its carry in state.
import functools
from dataclasses import dataclass

from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .board_contact import IMPACT_DEPTH, board_contact_func, frame_impact_funcs, frame_impact_stage
from .constraints import constraint_projector, distance_moves, xpbd_constraint_projector
from .integrate import verlet_integrator
from .sleep import AWAKE, HELD, sleep_stage
from .types import vec_types
from .wind import wind_stage

MAX_ATTACH = 4  # pinned or grabbed particles per flier used as long-range anchors


@dataclass(frozen=True)
class StepFlags:
    """What a scene uses; one compiled kernel per distinct value."""

    has_wind: bool = False
    exact_sqrt: bool = False
    jacobi: bool = False
    xpbd: bool = False
    long_range: bool = False
    sleeping: bool = False
    precision: str = "float32"
    carried: bool = False  #: compensated Verlet (integrate.carries): a group's own flag


@functools.cache
def attacher(scalar):
    """``attach_particles`` (long-range attachments) for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def attach_particles(
        p: int,
        f: int,
        nx: int,
        dx: scalar,
        dy: scalar,
        attach: wp.array2d(dtype=int),
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
    ):
        """Keep particle ``p`` within its rest distance of each anchor of flier ``f`` (unilateral)."""
        if inv_mass[p, f] > scalar(0.0):
            x = pos[p, f]
            rp = p / nx
            cp = p - rp * nx
            for k in range(MAX_ATTACH):
                a = attach[k, f]
                if a >= 0:
                    ra = a / nx
                    ca = a - ra * nx
                    rest = wp.sqrt(scalar((cp - ca) * (cp - ca)) * dx * dx + scalar((rp - ra) * (rp - ra)) * dy * dy)
                    xa = pos[a, f]
                    d = x - xa
                    len2 = wp.dot(d, d)
                    if len2 > rest * rest:
                        x = xa + d * (rest / wp.sqrt(len2))
            pos[p, f] = x

    return attach_particles


@functools.cache
def step_kernel(flags: StepFlags):
    """The fused step kernel specialised for ``flags`` (cached)."""
    scalar = {"float32": wp.float32, "float64": wp.float64}[flags.precision]
    vec2, vec3, vec4 = vec_types(scalar)
    project_constraint = constraint_projector(flags.exact_sqrt, scalar)
    project_xpbd = xpbd_constraint_projector(scalar)
    exact, approx = distance_moves(scalar)
    moves = exact if flags.exact_sqrt else approx
    verlet_particle = verlet_integrator(scalar, flags.carried)
    board_contact = board_contact_func(scalar)
    frame_reach, frame_impact_shift, _ = frame_impact_funcs(scalar)
    stop_flier = frame_impact_stage(scalar)
    apply_wind = wind_stage(scalar)
    attach_particles = attacher(scalar)
    settle_flier = sleep_stage(scalar)

    @wp.kernel(module="unique", enable_backward=False)
    def step_fliers(
        # Model:
        nx: int,
        ny: int,
        con_i: wp.array(dtype=int),
        con_j: wp.array(dtype=int),
        con_kind: wp.array(dtype=int),
        degree: wp.array(dtype=scalar),
        rest: wp.array2d(dtype=scalar),
        z_floor: wp.array(dtype=scalar),
        bounds: vec3,
        # Solver:
        substeps: int,
        iterations: int,
        h: scalar,
        damp: scalar,
        accel_h2: vec3,
        max_move: scalar,
        friction: scalar,
        omega: scalar,
        compliance_h2: vec2,
        # Control:
        clock: wp.array(dtype=scalar),
        wind_v0: vec3,
        wind_amp: scalar,
        wind_coef: scalar,
        wind_modes: wp.array(dtype=vec4),
        attach: wp.array2d(dtype=int),
        sleep_move2: scalar,
        sleep_frames: int,
        # State in/out:
        active: wp.array(dtype=int),
        rest_frames: wp.array(dtype=int),
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
        prev: wp.array2d(dtype=vec3),
        carry: wp.array2d(dtype=vec3),
        # Scratch:
        delta: wp.array2d(dtype=vec3),
        lam: wp.array2d(dtype=scalar),
    ):
        f = wp.tid()
        state = active[f]
        if state != AWAKE and state != HELD:  # an empty slot, or asleep
            return
        n = nx * ny
        n_con = con_i.shape[0]
        zf = z_floor[f]
        t0 = clock[0]
        allow = scalar(IMPACT_DEPTH) * wp.min(rest[0, f], rest[1, f])
        if wp.static(flags.has_wind):  # the frame's wind impulse, before its first substep
            wp.static(apply_wind)(f, nx, ny, t0, h, h * scalar(substeps), wind_v0, wind_amp, wind_coef,
                                  wind_modes, inv_mass, pos, prev)
        for s in range(substeps):
            reach = vec4(scalar(-1.0e30), scalar(-1.0e30), scalar(-1.0e30), scalar(-1.0e30))
            for p in range(n):
                wp.static(verlet_particle)(p, f, damp, accel_h2, max_move, inv_mass, pos, prev, carry)
                reach = wp.static(frame_reach)(pos[p, f], inv_mass[p, f], bounds, reach)
            wp.static(stop_flier)(f, n, wp.static(frame_impact_shift)(reach, allow), inv_mass, pos, prev)
            if wp.static(flags.xpbd):
                for c in range(n_con):
                    lam[c, f] = scalar(0.0)
            for it in range(iterations):
                if wp.static(flags.jacobi):
                    for p in range(n):
                        delta[p, f] = vec3(scalar(0.0), scalar(0.0), scalar(0.0))
                    for c in range(n_con):
                        i = con_i[c]
                        j = con_j[c]
                        wi = inv_mass[i, f]
                        wj = inv_mass[j, f]
                        if wi + wj > scalar(0.0):
                            d = pos[j, f] - pos[i, f]
                            mi, mj = wp.static(moves)(d, rest[con_kind[c], f], wi, wj)
                            delta[i, f] = delta[i, f] + mi * d
                            delta[j, f] = delta[j, f] - mj * d
                    for p in range(n):
                        pos[p, f] = pos[p, f] + (omega / degree[p]) * delta[p, f]
                elif wp.static(flags.xpbd):
                    for c in range(n_con):
                        wp.static(project_xpbd)(c, f, con_i, con_j, con_kind, rest, compliance_h2, inv_mass, pos, lam)
                else:
                    for c in range(n_con):
                        wp.static(project_constraint)(con_i[c], con_j[c], f, rest[con_kind[c], f], inv_mass, pos)
                if wp.static(flags.long_range):
                    if attach[0, f] >= 0:
                        for p in range(n):
                            wp.static(attach_particles)(p, f, nx, rest[0, f], rest[1, f], attach, inv_mass, pos)
                for p in range(n):
                    pos[p, f] = wp.static(board_contact)(pos[p, f], prev[p, f], zf, bounds, friction)
        if wp.static(flags.sleeping):
            if state == AWAKE:
                wp.static(settle_flier)(f, n, sleep_move2, sleep_frames, active, rest_frames, pos, prev)

    return step_fliers


@wp.kernel
def advance_clock(clock: wp.array(dtype=Any), dt: Any):
    """The simulated time lives on the device, so that a captured frame replays correctly."""
    clock[0] = clock[0] + dt
