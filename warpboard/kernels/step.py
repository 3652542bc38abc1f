# The generic design of the step: one thread per flier runs the whole frame of kernels/frame.py
# (its stages in that order) on the group's arrays in memory. One launch per group and frame,
# whatever the substep and iteration counts (a frame with paper-paper contacts, the same stages
# cut at the sweeps: sweep_kernels). It runs every scene: any grid size, either
# precision, every solver variant, every constraint family; on the CPU it is the design, and on a
# card the fallback of the faster two (step_unrolled.py, step_tiled.py).
#
# Solver variants, each compiled only where a scene asks for it (cached kernel factory keyed by
# the flags and the families' projections, wp.static inside):
# - Gauss-Seidel in the topology's order (each family in build order, or sorted by colour);
# - Jacobi: corrections accumulated from the positions at the start of the sweep, averaged by
#   each particle's constraint count and scaled by an over-relaxation factor omega
#   (Macklin et al. 2014, "Unified particle physics", sec. 4.2);
# - XPBD compliance (Macklin, Mueller, Chentanez 2016): Gauss-Seidel with a Lagrange multiplier
#   per constraint, reset each substep, giving an iteration-independent stiffness;
# - long-range attachments, the wind, sleeping, the compensated Verlet step (frame.py).
import functools
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .bending import BEND_OMEGA, SUM_LANES, bending_funcs, linear_combination
from .board_contact import board_contact_func, frame_impact_funcs, frame_impact_stage
from .constraints import attacher, sweeps_done, sweeps_turn
from .frame import FRAME_END, FRAME_START, SUBSTEP, SWEEP, StepFlags, stages, sweeps_on
from .integrate import verlet_integrator
from .paper_contact import contact_stages
from .sleep import AWAKE, HELD, sleep_stage
from .types import group_structs, vec_types
from .wind import wind_stage


def projections(families, scalar) -> tuple:
    """What a step kernel compiles of each family: ``(projection, arity, compliant, keeps a
    multiplier, reads the substep's start, coefficients, stretch)`` (coefficients: None, or a
    linear family's, solved by the bending stage and not projected)."""
    return tuple((f.projection(scalar), f.arity, f.compliance > 0.0, f.keeps_multiplier, f.reads_start,
                  f.coefficients, f.stretch) for f in families)


@functools.cache
def generic_stages(scalar, flags: StepFlags, families: tuple):
    """Every stage of kernels/frame.py for the generic design, as ``stage(f, m, s, c, p)`` functions
    of flier ``f`` in memory; ``families`` as :func:`projections` gives them."""
    _, vec3, _ = vec_types(scalar)
    GroupModel, GroupState, GroupControl, StepParams = group_structs(scalar)
    verlet_particle = verlet_integrator(scalar, flags.carried)
    board_contact = board_contact_func(scalar)
    frame_allow, frame_reach, _ = frame_impact_funcs(scalar)
    stop_flier = frame_impact_stage(scalar)
    attach_particles, anchor_slack = attacher(scalar, flags.paper_attach)[:2]
    settle_flier = sleep_stage(scalar)
    zero3 = vec3(scalar(0.0), scalar(0.0), scalar(0.0))

    @wp.func
    def verlet(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        for q in range(m.nx * m.ny):
            wp.static(verlet_particle)(q, f, p.damp, p.accel_h2, p.max_move, m.inv_mass, s.pos, s.prev, s.carry)

    @wp.func
    def frame_impact(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        n = m.nx * m.ny
        allow = wp.static(frame_allow)(wp.min(m.cell[0, f], m.cell[1, f]), p.accel_h2)
        keep = scalar(1.0)
        for q in range(n):
            keep = wp.static(frame_reach)(s.pos[q, f], s.prev[q, f], m.inv_mass[q, f], m.bounds, allow, keep)
        wp.static(stop_flier)(f, n, keep, m.inv_mass, s.pos, s.prev)

    @wp.func
    def reset_multipliers(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        for k in range(m.con_rest.shape[0]):
            p.lam[k, f] = scalar(0.0)

    def family_sweep(k: int, project, arity: int, compliant: bool, keeps: bool, start: bool, coefficients=None,
                     stretch: bool = False, now: bool = False):
        """Gauss-Seidel (or, with flags.jacobi, the accumulation of Jacobi's corrections) over
        family ``k``'s constraints (``compliant``: it reads alpha; ``keeps``: its multipliers;
        ``start``: its projection takes the substep's start positions too, or with ``now`` the
        current ones in their place: a projection along the current directions, frame.py)."""

        track = flags.converge and stretch and arity == 2

        @wp.func
        def sweep(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
            span = m.families[k]
            worst = scalar(0.0)
            for q in range(span[1]):
                con = span[0] + q
                e = span[2] + q * wp.static(arity)
                i0 = m.con_index[e]
                i1 = m.con_index[e + 1]
                w0 = m.inv_mass[i0, f]
                w1 = m.inv_mass[i1, f]
                w = w0 + w1
                if wp.static(arity >= 3):
                    i2 = m.con_index[e + 2]
                    w2 = m.inv_mass[i2, f]
                    w = w + w2
                if wp.static(arity >= 4):
                    i3 = m.con_index[e + 3]
                    w3 = m.inv_mass[i3, f]
                    w = w + w3
                if w > scalar(0.0):  # not every particle held
                    row = m.con_rest[con]
                    alpha = scalar(0.0)
                    lam = scalar(0.0)
                    if wp.static(compliant):
                        alpha = p.alpha[row]
                    if wp.static(keeps):
                        lam = p.lam[con, f]
                    x0 = s.pos[i0, f]
                    x1 = s.pos[i1, f]
                    if wp.static(start and now):
                        q0 = x0
                        q1 = x1
                    if wp.static(start and not now):
                        q0 = s.prev[i0, f]
                        q1 = s.prev[i1, f]
                    if wp.static(arity == 2 and start):
                        d0, d1, lam = wp.static(project)(x0, x1, q0, q1, w0, w1, m.rest[row, f], alpha, lam)
                    if wp.static(arity == 2 and not start):
                        d0, d1, lam = wp.static(project)(x0, x1, w0, w1, m.rest[row, f], alpha, lam)
                    if wp.static(arity >= 3):
                        x2 = s.pos[i2, f]
                        if wp.static(start and now):
                            q2 = x2
                        if wp.static(start and not now):
                            q2 = s.prev[i2, f]
                    if wp.static(arity == 3 and start):
                        d0, d1, d2, lam = wp.static(project)(x0, x1, x2, q0, q1, q2, w0, w1, w2, m.rest[row, f], alpha,
                                                             lam)
                    if wp.static(arity == 3 and not start):
                        d0, d1, d2, lam = wp.static(project)(x0, x1, x2, w0, w1, w2, m.rest[row, f], alpha, lam)
                    if wp.static(arity == 4):
                        x3 = s.pos[i3, f]
                        if wp.static(start and now):
                            q3 = x3
                        if wp.static(start and not now):
                            q3 = s.prev[i3, f]
                    if wp.static(arity == 4 and start):
                        d0, d1, d2, d3, lam = wp.static(project)(x0, x1, x2, x3, q0, q1, q2, q3, w0, w1, w2, w3,
                                                                 m.rest[row, f], alpha, lam)
                    if wp.static(arity == 4 and not start):
                        d0, d1, d2, d3, lam = wp.static(project)(x0, x1, x2, x3, w0, w1, w2, w3, m.rest[row, f],
                                                                 alpha, lam)
                    if wp.static(keeps):
                        p.lam[con, f] = lam
                    if wp.static(track):
                        r0 = m.rest[row, f]
                        worst = wp.max(worst, wp.length_sq(d0 - d1) / (r0 * r0))
                    if wp.static(flags.jacobi):
                        p.delta[i0, f] = p.delta[i0, f] + d0
                        p.delta[i1, f] = p.delta[i1, f] + d1
                        if wp.static(arity >= 3):
                            p.delta[i2, f] = p.delta[i2, f] + d2
                        if wp.static(arity >= 4):
                            p.delta[i3, f] = p.delta[i3, f] + d3
                    else:
                        s.pos[i0, f] = x0 + d0
                        s.pos[i1, f] = x1 + d1
                        if wp.static(arity >= 3):
                            s.pos[i2, f] = x2 + d2
                        if wp.static(arity >= 4):
                            s.pos[i3, f] = x3 + d3
            if wp.static(track):
                p.residual[f] = wp.max(p.residual[f], worst)

        return sweep

    types = (GroupModel, GroupState, GroupControl, StepParams)
    converge = flags.converge
    bending = bending_stage(scalar, families, types, flags.creases)

    def constraints_stage(now: bool):
        """The "constraints" stage (``now``: "constraints_now", frame.py)."""
        project_families = sequence([family_sweep(k, *fam, now=now) for k, fam in enumerate(families)
                                     if fam[5] is None], types)

        @wp.func
        def constraints(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
            if wp.static(converge):
                p.residual[f] = scalar(0.0)
            if wp.static(flags.jacobi):
                for q in range(m.nx * m.ny):
                    p.delta[q, f] = zero3
            wp.static(project_families)(f, m, s, c, p)
            if wp.static(flags.jacobi):
                for q in range(m.nx * m.ny):
                    s.pos[q, f] = s.pos[q, f] + (p.omega / m.degree[q]) * p.delta[q, f]

        return constraints

    @wp.func
    def long_range(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        if c.attach[0, f] >= 0:
            sigma = scalar(0.0)
            if wp.static(flags.paper_attach):
                sigma = wp.static(anchor_slack)(f, m, c, s.pos)
            for q in range(m.nx * m.ny):
                wp.static(attach_particles)(q, f, m, c, s.pos, s.prev, sigma)

    @wp.func
    def contact(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        zf = m.z_floor[f]
        for q in range(m.nx * m.ny):
            s.pos[q, f] = wp.static(board_contact)(s.pos[q, f], s.prev[q, f], zf, m.bounds, p.friction)

    @wp.func
    def sleep(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        if s.active[f] == AWAKE:
            wp.static(settle_flier)(f, m.nx * m.ny, p.sleep_move2, p.sleep_frames, s.active, s.rest_frames, s.pos,
                                    s.prev)

    return {**contact_stages(scalar, (GroupModel, GroupState, GroupControl, StepParams)),
            "wind": wind_stage(scalar), "verlet": verlet, "frame_impact": frame_impact,
            "reset_multipliers": reset_multipliers, "bending": bending, "constraints": constraints_stage(False),
            "constraints_now": constraints_stage(True), "long_range": long_range, "board_contact": contact, "sleep": sleep}


def bending_stage(scalar, families: tuple, types, creases: bool = False):
    """The generic design's bending stage (kernels/bending.py) over the linear ones of
    ``families`` (:func:`projections`), for flier ``f`` in memory: the substep's prediction kept
    in ``p.target``, h^2 K x and z in ``p.delta``, h^2 K_ii in ``p.diag``; ``creases``: with the
    creases' force of a creased flier in its prediction (kernels/crease.py)."""
    _, vec3, _ = vec_types(scalar)
    (stiffness_h2, descent_direction, descent_terms, descent_motion, descent_step, descent_move, relax, _,
     crease_load) = bending_funcs(scalar)
    zero3 = vec3(scalar(0.0), scalar(0.0), scalar(0.0))
    linear = [(k, fam[1], fam[5]) for k, fam in enumerate(families) if fam[5] is not None]
    GroupModel, GroupState, GroupControl, StepParams = types
    if not linear:
        return sequence([], types)

    def family_pass(k: int, arity: int, b: tuple, mode: str):
        """One pass over linear family ``k``'s constraints, C of the vectors in ``src``: "grad"
        adds each one's b_a h^2 k C to ``p.delta`` at its particles (and "diag" h^2 k b_a^2 to
        ``p.diag``); "curv" returns the family's terms of z.(h^2 K) z (``src``: z)."""
        combine = linear_combination(b, scalar)
        bb = tuple(b) + (0.0,) * (4 - arity)
        b0, b1, b2, b3 = (scalar(v) for v in bb)
        s0, s1, s2, s3 = (scalar(v * v) for v in bb)

        @wp.func
        def run(f: int, m: Any, src: Any, p: Any, lane: int, base: int, acc: Any):
            span = m.families[k]
            first = int(0)
            step = int(1)
            if wp.static(mode == "curv"):  # partial sum ``lane``: the terms j = lane (mod SUM_LANES)
                first = ((lane - base) % wp.static(SUM_LANES) + wp.static(SUM_LANES)) % wp.static(SUM_LANES)
                step = wp.static(SUM_LANES)
            for q in range(first, span[1], step):
                con = span[0] + q
                e = span[2] + q * wp.static(arity)
                i0 = m.con_index[e]
                i1 = m.con_index[e + 1]
                x0 = src[i0, f]
                x1 = src[i1, f]
                if wp.static(arity >= 3):
                    i2 = m.con_index[e + 2]
                    x2 = src[i2, f]
                if wp.static(arity >= 4):
                    i3 = m.con_index[e + 3]
                    x3 = src[i3, f]
                if wp.static(arity == 2):
                    cv = wp.static(combine)(x0, x1)
                if wp.static(arity == 3):
                    cv = wp.static(combine)(x0, x1, x2)
                if wp.static(arity == 4):
                    cv = wp.static(combine)(x0, x1, x2, x3)
                row = m.con_rest[con]
                kh2 = wp.static(stiffness_h2)(m.rest[row, f], p.alpha[row])
                if wp.static(mode == "curv"):
                    acc = acc + wp.static(descent_terms)(cv, kh2)
                else:
                    g = cv * kh2
                    p.delta[i0, f] = p.delta[i0, f] + g * wp.static(b0)
                    p.delta[i1, f] = p.delta[i1, f] + g * wp.static(b1)
                    if wp.static(arity >= 3):
                        p.delta[i2, f] = p.delta[i2, f] + g * wp.static(b2)
                    if wp.static(arity >= 4):
                        p.delta[i3, f] = p.delta[i3, f] + g * wp.static(b3)
                    if wp.static(mode == "diag"):
                        p.diag[i0, f] = p.diag[i0, f] + kh2 * wp.static(s0)
                        p.diag[i1, f] = p.diag[i1, f] + kh2 * wp.static(s1)
                        if wp.static(arity >= 3):
                            p.diag[i2, f] = p.diag[i2, f] + kh2 * wp.static(s2)
                        if wp.static(arity >= 4):
                            p.diag[i3, f] = p.diag[i3, f] + kh2 * wp.static(s3)
            return acc, base + span[1]

        return run

    def chain(mode: str):
        """Every linear family's pass of ``mode`` in turn, ``acc`` carried through them (``base``:
        the linear constraints before the family's, for the partial sums of "curv")."""
        passes = [family_pass(k, arity, b, mode) for k, arity, b in linear]

        def link(i):
            if i == len(passes) - 1:
                return passes[i]
            head, tail = passes[i], link(i + 1)

            @wp.func
            def both(f: int, m: Any, src: Any, p: Any, lane: int, base: int, acc: Any):
                a, b = wp.static(head)(f, m, src, p, lane, base, acc)
                return wp.static(tail)(f, m, src, p, lane, b, a)

            return both

        return link(0)

    grad_diag, grad, curv = chain("diag"), chain("grad"), chain("curv")

    @wp.func
    def bending(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        n = m.nx * m.ny
        creased = False
        if wp.static(creases):
            creased = s.creased[f] != 0
        for q in range(n):  # 1. the prediction kept; the iteration starts without the load
            x = s.pos[q, f]
            xt = x
            if wp.static(creases):
                if creased:
                    xt = x + wp.static(crease_load)(m.inv_mass[q, f], s.crease_force[q, f], p.h)
            p.target[q, f] = xt
            s.pos[q, f] = wp.where(m.inv_mass[q, f] > scalar(0.0), x - p.accel_h2, x)
            p.delta[q, f] = zero3
            p.diag[q, f] = scalar(0.0)
        wp.static(grad_diag)(f, m, s.pos, p, 0, 0, zero3)
        num = zero3
        motion = scalar(0.0)
        curv_sum = zero3
        for lane in range(wp.static(SUM_LANES)):  # 2. steepest descent, preconditioned by M
            part = zero3  # the partial sums (bending.SUM_LANES)
            moved = scalar(0.0)
            for q in range(lane, n, wp.static(SUM_LANES)):
                load = p.accel_h2
                if wp.static(creases):
                    if creased:
                        load = load + wp.static(crease_load)(m.inv_mass[q, f], s.crease_force[q, f], p.h)
                z, t = wp.static(descent_direction)(m.inv_mass[q, f], p.delta[q, f], load)
                p.delta[q, f] = z
                part = part + t
                moved = moved + wp.static(descent_motion)(s.pos[q, f] - s.prev[q, f], m.inv_mass[q, f])
            num = num + part
            motion = motion + moved
        for lane in range(wp.static(SUM_LANES)):
            part, _end = wp.static(curv)(f, m, p.delta, p, lane, 0, zero3)
            curv_sum = curv_sum + part
        each, alen, blend = wp.static(descent_step)(num, curv_sum, motion)
        for q in range(n):
            s.pos[q, f] = wp.static(descent_move)(s.pos[q, f], p.delta[q, f], each, alen, blend)
            p.delta[q, f] = zero3
        wp.static(grad)(f, m, s.pos, p, 0, 0, zero3)
        for q in range(n):  # 3. a damped Jacobi sweep
            s.pos[q, f] = wp.static(relax)(s.pos[q, f], p.target[q, f], m.inv_mass[q, f], p.delta[q, f],
                                           p.diag[q, f], scalar(BEND_OMEGA))

    return bending


def sequence(funcs, types):
    """One ``wp.func`` that calls each of ``funcs`` in turn with the same arguments, ``f`` and the
    four structs of ``types``; an empty list is a function that does nothing."""
    GroupModel, GroupState, GroupControl, StepParams = types
    if not funcs:
        @wp.func
        def nothing(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
            pass

        return nothing
    if len(funcs) == 1:
        return funcs[0]
    head, tail = funcs[0], sequence(funcs[1:], types)

    @wp.func
    def both(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        wp.static(head)(f, m, s, c, p)
        wp.static(tail)(f, m, s, c, p)

    return both


def sweep_dispatch(sweep, sweep_on, later: bool, types):
    """``one_sweep(f, m, s, c, p, now)``: a sweep of the first sweeps' stages ``sweep`` or, with
    ``later`` compiled in and ``now`` (frame.py), of the later sweeps' ``sweep_on``."""
    GroupModel, GroupState, GroupControl, StepParams = types

    @wp.func
    def one_sweep(f: int, m: GroupModel, s: GroupState, c: GroupControl, p: StepParams, now: bool):
        if wp.static(later):
            if now:
                wp.static(sweep_on)(f, m, s, c, p)
            else:
                wp.static(sweep)(f, m, s, c, p)
        else:
            wp.static(sweep)(f, m, s, c, p)

    return one_sweep


def frame_sections(flags: StepFlags, families: tuple):
    """The generic design's frame for ``flags`` and ``families``: ``(scalar, types, (start,
    substep, end), later, one_sweep)``, its sections as chained stage functions, whether the later
    sweeps differ (frame.sweeps_on) and a sweep (:func:`sweep_dispatch`)."""
    scalar = {"float32": wp.float32, "float64": wp.float64}[flags.precision]
    types = group_structs(scalar)
    impl = generic_stages(scalar, flags, families)
    start, substep, sweep, end = (sequence([impl[name] for name in stages(section, flags)], types)
                                  for section in (FRAME_START, SUBSTEP, SWEEP, FRAME_END))
    later = sweeps_on(flags, any(fam[4] for fam in families))
    sweep_on = sequence([impl[name] for name in stages(SWEEP, flags, later=True)], types)
    return scalar, types, (start, substep, end), later, sweep_dispatch(sweep, sweep_on, later, types)


@functools.cache
def step_kernel(flags: StepFlags, families: tuple):
    """The generic step kernel for ``flags`` and ``families`` (:func:`projections`), cached."""
    scalar, types, (start, substep, end), later, one_sweep = frame_sections(flags, families)
    GroupModel, GroupState, GroupControl, StepParams = types

    @wp.kernel(module="unique", enable_backward=False)
    def step_fliers(m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        f = wp.tid()
        state = s.active[f]
        if state != AWAKE and state != HELD:  # an empty slot, or asleep
            return
        wp.static(start)(f, m, s, c, p)
        for _sub in range(p.substeps):
            wp.static(substep)(f, m, s, c, p)
            now = bool(False)  # frame.py: the later sweeps' directions
            if wp.static(later):
                last = scalar(1.0e30)
            for it in range(p.sweeps_max):
                wp.static(one_sweep)(f, m, s, c, p, now)
                if wp.static(flags.converge):
                    res = p.residual[f]
                    if sweeps_done(it, p.iterations, p.sweeps_tight, state == AWAKE, res, p.tol2, p.tol2_loose):
                        break
                    if wp.static(later):
                        now = sweeps_turn(now, it, p.iterations, res, last)
                        last = res
        wp.static(end)(f, m, s, c, p)

    return step_fliers


@functools.cache
def sweep_kernels(flags: StepFlags, families: tuple):
    """The generic design's frame cut into launches, for a frame whose sweeps read other fliers
    between sweeps (paper-paper contacts, kernels/paper_contact.py): ``(start, substep, sweep,
    end)``, each over the group's slots with :func:`step_kernel`'s arguments, ``sweep`` with the
    sweep's index ``it`` too. A frame is ``start``, then per substep ``substep`` and
    ``p.sweeps_max`` x ``sweep``, then ``end``: the stages, the test of the tolerance and the turn
    of the later sweeps as :func:`step_kernel` runs them, a flier's state between sweeps in
    ``p.turn`` and ``p.turn_last``."""
    scalar, types, (start, substep, end), later, one_sweep = frame_sections(flags, families)
    GroupModel, GroupState, GroupControl, StepParams = types

    @wp.func
    def stepping(s: GroupState, f: int) -> bool:
        state = s.active[f]
        return state == AWAKE or state == HELD

    @wp.kernel(module="unique", enable_backward=False)
    def start_fliers(m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        f = wp.tid()
        if stepping(s, f):
            wp.static(start)(f, m, s, c, p)

    @wp.kernel(module="unique", enable_backward=False)
    def substep_fliers(m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        f = wp.tid()
        if stepping(s, f):
            wp.static(substep)(f, m, s, c, p)
            p.turn[f] = wp.vec2i(0, 0)
            p.turn_last[f] = scalar(1.0e30)

    @wp.kernel(module="unique", enable_backward=False)
    def sweep_fliers(m: GroupModel, s: GroupState, c: GroupControl, p: StepParams, it: int):
        f = wp.tid()
        if not stepping(s, f):
            return
        t = p.turn[f]
        if t[0] != 0:  # this substep's sweeps are done
            return
        now = t[1] != 0
        wp.static(one_sweep)(f, m, s, c, p, now)
        if wp.static(flags.converge):
            res = p.residual[f]
            if sweeps_done(it, p.iterations, p.sweeps_tight, s.active[f] == AWAKE, res, p.tol2, p.tol2_loose):
                t[0] = 1
            elif wp.static(later):
                now = sweeps_turn(now, it, p.iterations, res, p.turn_last[f])
                p.turn_last[f] = res
                t[1] = wp.where(now, 1, 0)
            p.turn[f] = t

    @wp.kernel(module="unique", enable_backward=False)
    def end_fliers(m: GroupModel, s: GroupState, c: GroupControl, p: StepParams):
        f = wp.tid()
        if stepping(s, f):
            wp.static(end)(f, m, s, c, p)

    return start_fliers, substep_fliers, sweep_fliers, end_fliers


@wp.kernel
def advance_clock(clock: wp.array(dtype=Any), dt: Any):
    """The simulated time lives on the device, so that a captured frame replays correctly."""
    clock[0] = clock[0] + dt
