# Stage: creases, after the step kernel, a thread per flier slot, once a frame, in the groups whose
# linear families crease (SimConfig.crease_angle > 0, ConstraintFamily.hinge). Paper folded past
# its elastic limit keeps part of the fold: the fold's rest angle follows it (ideal plasticity, as
# the plastic hinges of Narain et al. 2013, "Folding and crumpling adaptive sheets", and Burgoon
# et al. 2006, "Discrete shells origami").
#
# Each linear constraint j keeps a rest offset u0_j, an angle (rad) about the sheet's normal n_j
# (the mean of its particles' grid normals): its rest value is C_j = r_j = u0_j L_j n_j, with L_j
# its hinge length (C . n = L theta for a small hinge angle theta), so the bending energy is
# sum_j k_j / 2 |C_j(x) - r_j|^2. Each frame, for a flier that a finger holds or that has a crease:
#   1. while a finger holds it: u_j = C_j(x) . n_j / L_j; where |u_j - u0_j| > the yield u_y
#      (2 sin(crease_angle / 2)), u0_j moves to within u_y of u_j, unless the flier is stretched
#      (CREASE_STRAIN);
#   2. the rest offsets' force F_i = sum_j k_j b_ja r_j (N) at each particle: the bending energy
#      of the offsets is that of the flat rest shape less F . x (up to a constant), so the
#      bending stage takes the crease as a load, w_i h^2 F_i added to its prediction
#      (kernels/bending.py), the normals kept from the frame's end (one frame behind);
#   3. ``creased[f]``: 1 where any offset is not 0 (the bending stage reads F only then).
# A flier with no finger on it and no crease costs one read of two words a frame; a sleeping one
# keeps its offsets. Where a constraint's particle normals cancel (paper folded flat through it),
# n_j is not defined: its offset keeps its value and adds no force in that frame.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .bending import linear_combination
from .sleep import AWAKE, HELD
from .types import group_structs, vec_types

#: a flier with a stretch pair (structural or shear) longer than its rest length by more than
#: this share does not yield anywhere: paper stretched that much is in a state the sweeps have
#: not yet solved (a finger pulled past the paper's reach, paper jerked a metre in a frame), and
#: bends recorded from it would be creases that the paper's own length cannot take (they held
#: a flier crumpled by violence at 0.3 % RMS stretch, awake, for good)
CREASE_STRAIN = 0.01
#: the length of the sum of a constraint's particle normals (unit vectors, 3 or 4 of them) under
#: which its normal is not defined (they cancel: paper folded flat through it)
NORMAL_FLOOR = 0.5


@functools.cache
def crease_funcs(scalar):
    """``(particle_normal, flier_stretch, plastic_offset)`` for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)
    GroupModel = group_structs(scalar)[0]

    @wp.func
    def particle_normal(q: int, f: int, nx: int, ny: int, pos: wp.array2d(dtype=vec3)):
        """The unit normal of the grid at particle ``q`` (central differences along its row and
        column, one-sided at the edges; the printed side's, +z when flat): 0 where degenerate."""
        r = q // nx
        c = q - r * nx
        u = pos[r * nx + wp.min(c + 1, nx - 1), f] - pos[r * nx + wp.max(c - 1, 0), f]
        v = pos[wp.min(r + 1, ny - 1) * nx + c, f] - pos[wp.max(r - 1, 0) * nx + c, f]
        n = wp.cross(u, v)
        ln = wp.length(n)
        return wp.where(ln > scalar(0.0), n / wp.where(ln > scalar(0.0), ln, scalar(1.0)), n)

    @wp.func
    def flier_stretch(f: int, m: GroupModel, pos: wp.array2d(dtype=vec3)):
        """The largest stretch (l - l0) / l0 of the flier's stretch pairs (structural and shear)."""
        worst = scalar(0.0)
        for c in range(m.stretch_rest.shape[0]):
            l0 = m.rest[m.stretch_rest[c], f]
            d = pos[m.stretch_index[2 * c + 1], f] - pos[m.stretch_index[2 * c], f]
            worst = wp.max(worst, (wp.length(d) - l0) / l0)
        return worst

    @wp.func
    def plastic_offset(u: scalar, u0: scalar, yield_: scalar):
        """The rest offset after a hinge at ``u`` (rad) loads one at ``u0`` with yield ``yield_``."""
        e = u - u0
        return wp.where(e > yield_, u - yield_, wp.where(e < -yield_, u + yield_, u0))

    return particle_normal, flier_stretch, plastic_offset


@functools.cache
def crease_kernel(scalar, linear: tuple):
    """``update_creases`` over the families ``linear``, ``((family index, arity, coefficients),
    ...)``: the linear families that crease, in the topology's order; for ``scalar`` precision
    (cached)."""
    _, vec3, _ = vec_types(scalar)
    GroupModel, GroupState, _, StepParams = group_structs(scalar)
    particle_normal, flier_stretch, plastic_offset = crease_funcs(scalar)
    zero3 = vec3(scalar(0.0), scalar(0.0), scalar(0.0))

    def family_pass(k: int, arity: int, b: tuple):
        """Steps 1 and 2 over linear family ``k``, its offsets from row ``base`` of ``offsets``;
        returns (the next family's first row, whether any offset is not 0)."""
        combine = linear_combination(b, scalar)
        bb = tuple(float(v) for v in b) + (0.0,) * (4 - arity)

        @wp.func
        def run(f: int, base: int, m: GroupModel, s: GroupState, p: StepParams, hinge: wp.array2d(dtype=scalar),
                offsets: wp.array2d(dtype=scalar), yield_: scalar, fold: bool):
            span = m.families[k]
            hh = p.h * p.h
            nx = m.nx
            ny = m.ny
            creased = int(0)
            for q in range(span[1]):
                con = span[0] + q
                e = span[2] + q * wp.static(arity)
                i0 = m.con_index[e]
                i1 = m.con_index[e + 1]
                x0 = s.pos[i0, f]
                x1 = s.pos[i1, f]
                ns = particle_normal(i0, f, nx, ny, s.pos) + particle_normal(i1, f, nx, ny, s.pos)
                if wp.static(arity == 2):
                    cv = wp.static(combine)(x0, x1)
                if wp.static(arity >= 3):
                    i2 = m.con_index[e + 2]
                    ns = ns + particle_normal(i2, f, nx, ny, s.pos)
                if wp.static(arity == 3):
                    cv = wp.static(combine)(x0, x1, s.pos[i2, f])
                if wp.static(arity == 4):
                    i3 = m.con_index[e + 3]
                    ns = ns + particle_normal(i3, f, nx, ny, s.pos)
                    cv = wp.static(combine)(x0, x1, s.pos[i2, f], s.pos[i3, f])
                ln = wp.length(ns)
                row = m.con_rest[con]
                u0 = offsets[base + q, f]
                if ln > scalar(NORMAL_FLOOR):
                    n = ns / ln
                    hl = hinge[row, f]
                    if fold:
                        u0 = plastic_offset(wp.dot(cv, n) / hl, u0, yield_)
                        offsets[base + q, f] = u0
                    if u0 != scalar(0.0):
                        # k r = u0 L n / (rest compliance), compliance = alpha h^2
                        g = n * (u0 * hl / (m.rest[row, f] * p.alpha[row] * hh))
                        s.crease_force[i0, f] = s.crease_force[i0, f] + g * scalar(wp.static(bb[0]))
                        s.crease_force[i1, f] = s.crease_force[i1, f] + g * scalar(wp.static(bb[1]))
                        if wp.static(arity >= 3):
                            s.crease_force[i2, f] = s.crease_force[i2, f] + g * scalar(wp.static(bb[2]))
                        if wp.static(arity >= 4):
                            s.crease_force[i3, f] = s.crease_force[i3, f] + g * scalar(wp.static(bb[3]))
                if u0 != scalar(0.0):
                    creased = 1
            return base + span[1], creased

        return run

    def chain(i: int):
        head = family_pass(*linear[i])
        if i == len(linear) - 1:
            return head
        tail = chain(i + 1)

        @wp.func
        def both(f: int, base: int, m: GroupModel, s: GroupState, p: StepParams, hinge: wp.array2d(dtype=scalar),
                 offsets: wp.array2d(dtype=scalar), yield_: scalar, fold: bool):
            nxt, a = wp.static(head)(f, base, m, s, p, hinge, offsets, yield_, fold)
            last, b = wp.static(tail)(f, nxt, m, s, p, hinge, offsets, yield_, fold)
            return last, wp.max(a, b)

        return both

    passes = chain(0)

    @wp.kernel(module="unique", enable_backward=False)
    def update_creases(m: GroupModel, s: GroupState, p: StepParams, hinge: wp.array2d(dtype=scalar),
                       offsets: wp.array2d(dtype=scalar), yield_: scalar):
        """Steps 1-3 of kernels/crease.py for the flier in slot ``f``: its offsets ``offsets``
        (linear constraints, slots) rad, its hinge lengths ``hinge`` (rest rows, slots) m."""
        f = wp.tid()
        state = s.active[f]
        held = state == HELD
        if not held and (state != AWAKE or s.creased[f] == 0):  # no finger, no crease, or asleep
            return
        for q in range(m.nx * m.ny):
            s.crease_force[q, f] = zero3
        # only a finger's hold folds paper past its yield: with the offsets free to follow after
        # the release too, a creased A4 sheet on two pins kept moving at 7 mm/s, for good
        fold = False
        if held:
            fold = wp.static(flier_stretch)(f, m, s.pos) < scalar(CREASE_STRAIN)
        _, creased = wp.static(passes)(f, 0, m, s, p, hinge, offsets, yield_, fold)
        s.creased[f] = creased

    return update_creases
