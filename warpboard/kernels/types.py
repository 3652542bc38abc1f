# Vector types of each floating-point precision the kernels are compiled for, and the structs
# that every step kernel takes: a group's model, state, control and step parameters, one Warp
# struct each (as Newton and MuJoCo Warp pass theirs), so that every design launches with the
# same four arguments and every stage function has the same signature.
import functools

import warp as wp


@functools.cache
def vec_types(scalar):
    """``(vec2, vec3, vec4)`` of ``scalar`` (wp.float32 or wp.float64)."""
    return wp.types.vector(2, scalar), wp.types.vector(3, scalar), wp.types.vector(4, scalar)


def scalar_type(precision: str):
    """Warp scalar type of a :class:`~warpboard.SimConfig` precision name."""
    return {"float32": wp.float32, "float64": wp.float64}[precision]


@functools.cache
def group_structs(scalar):
    """``(GroupModel, GroupState, GroupControl, StepParams)``: the Warp structs of one group of
    fliers (one grid shape and substep count) in ``scalar`` precision. Arrays are particle-major
    and flier-minor: ``pos[p, f]`` is particle ``p`` of the flier in slot ``f``."""
    _, vec3, vec4 = vec_types(scalar)

    @wp.struct
    class GroupModel:
        """What does not change as the group steps."""

        nx: int  #: particles along a flier's rows
        ny: int  #: particles along its columns
        bounds: vec3  #: the board's (width, height, depth), m
        #: each constraint family's (first constraint, constraint count, first entry of con_index)
        families: wp.array(dtype=wp.vec3i)
        con_index: wp.array(dtype=int)  #: every family's particle indices, ``arity`` entries a constraint
        con_rest: wp.array(dtype=int)  #: each constraint's row of ``rest``
        degree: wp.array(dtype=scalar)  #: constraints on each particle (Jacobi averaging)
        stretch_index: wp.array(dtype=int)  #: the stretch families' pairs (i, j), flat
        stretch_rest: wp.array(dtype=int)  #: the row of ``rest`` of each pair
        rest: wp.array2d(dtype=scalar)  #: (rest rows, slots): each family's rest data of each flier
        cell: wp.array2d(dtype=scalar)  #: (3, slots): a cell's width, height and diagonal, m
        z_floor: wp.array(dtype=scalar)  #: (slots,) the flier's stacking height on the board, m
        inv_mass: wp.array2d(dtype=scalar)  #: (particles, slots) 1/kg, 0 where a pin or a finger holds it

    @wp.struct
    class GroupState:
        """What the step advances."""

        clock: wp.array(dtype=scalar)  #: (1,) simulated time, s
        active: wp.array(dtype=int)  #: (slots,) slot state: kernels.sleep.EMPTY, AWAKE, ...
        rest_frames: wp.array(dtype=int)  #: (slots,) frames in a row the flier stayed still
        health: wp.array(dtype=int)  #: (slots,) frames since the last stretch check, or (< 0) of a restore
        strained: wp.array(dtype=int)  #: (slots,) stretch checks in a row over the limit
        pos: wp.array2d(dtype=vec3)  #: (particles, slots) m
        prev: wp.array2d(dtype=vec3)  #: (particles, slots) positions a substep ago, m
        carry: wp.array2d(dtype=vec3)  #: what rounding left out of each last move, m (carried groups; else (1, 1))
        #: (slots,) whether the flier has a crease (kernels/crease.py; else (1,))
        creased: wp.array(dtype=int)
        #: (particles, slots) the creases' rest offsets as a force, N (else (1, 1))
        crease_force: wp.array2d(dtype=vec3)

    @wp.struct
    class GroupControl:
        """The inputs: the air and the anchors of pins and fingers."""

        #: (2 + 3 GUST_MODES,): (v0, gust amplitude) m/s, (0.5 rho C_d, 0, 0, 0) kg/m^3, then the
        #: gust waves (kx, ky, omega, phase) (kernels/wind.py)
        wind: wp.array(dtype=vec4)
        attach: wp.array2d(dtype=int)  #: (MAX_ATTACH, slots) long-range anchors, -1: none (else (1, 1))
        # paper-paper contacts in the sweeps (SimConfig.collisions; kernels/paper_contact.py), over
        # the collision stage's vertices of every flier of every group; else (1,) each
        gid: wp.array(dtype=int)  #: (slots,) the flier's index in the collision arrays, -1: none
        near: wp.array(dtype=int)  #: (fliers,) whether the flier has contact candidates this frame
        self_cand: wp.array(dtype=int)  #: (fliers,) whether it has candidates of its own (folded) paper
        face_cand: wp.array(dtype=int)  #: (fliers,) whether its triangles or edges have candidates
        vstart: wp.array(dtype=int)  #: (fliers + 1,) each flier's first vertex
        vert_flier: wp.array(dtype=int)  #: (vertices,) its flier
        flier_z: wp.array(dtype=wp.float64)  #: (fliers,) each flier's stacking height, m
        #: (vertices, 8) candidate triangles, 2 t + side (1: the particle is kept below the face), -1: none
        cand: wp.array2d(dtype=int)
        tris: wp.array(dtype=wp.vec3i)  #: (triangles,) vertices of each triangle
        tri_flier: wp.array(dtype=int)  #: (triangles,) its flier
        tstart: wp.array(dtype=int)  #: (fliers + 1,) each flier's first triangle
        #: (triangles, 8) other fliers' particles that have the triangle as a candidate,
        #: 2 v + side (1: the particle is kept below the face), -1: none
        rcand: wp.array2d(dtype=int)
        estart: wp.array(dtype=int)  #: (fliers + 1,) each flier's first edge
        edges: wp.array(dtype=wp.vec2i)  #: (edges,) vertices of each edge
        edge_flier: wp.array(dtype=int)  #: (edges,) its flier
        ecand: wp.array2d(dtype=int)  #: (edges, 8) candidate edges, 2 e + side (1: below), -1: none
        obst_x: wp.array(dtype=wp.vec3d)  #: (vertices,) position at the start of the sweep, m
        obst_q: wp.array(dtype=wp.vec3d)  #: (vertices,) position at the start of the substep, m
        obst_w: wp.array(dtype=wp.float64)  #: (vertices,) inverse mass, 1/kg

    @wp.struct
    class StepParams:
        """A group's substep constants (from the settings) and the solver's scratch."""

        substeps: int
        iterations: int
        h: scalar  #: substep, s
        damp: scalar  #: exp(-damping h)
        accel_h2: vec3  #: (gravity + push) h^2, m
        max_move: scalar  #: max_speed h, m
        friction: scalar
        omega: scalar  #: Jacobi relaxation
        alpha: wp.array(dtype=scalar)  #: compliance / h^2 of each rest row's family, 1/kg
        sleep_move2: scalar  #: (sleep_speed h)^2, m^2
        sleep_frames: int
        delta: wp.array2d(dtype=vec3)  #: Jacobi corrections, or the generic design's bending's h^2 K x and z (else (1, 1))
        target: wp.array2d(dtype=vec3)  #: the generic design's bending's x_t, the Verlet prediction, m (else (1, 1))
        bend_lin: wp.array2d(dtype=int)  #: the tiled design's linear constraints, (C, 2) packed (else (1, 2))
        bend_inc: wp.array2d(dtype=int)  #: the tiled design's particles' linear constraints (n, k) (else (1, 1))
        bend_coef: wp.array2d(dtype=wp.vec2)  #: their weights b_a and b_a^2 in them, float32 (n, k) (else (1, 1))
        diag: wp.array2d(dtype=scalar)  #: the generic design's bending's h^2 K_ii, kg (else (1, 1))
        lam: wp.array2d(dtype=scalar)  #: XPBD multipliers, (constraints, slots) (else (1, 1))
        sweeps_max: int  #: the most sweeps a substep (StepFlags.converge; else ``iterations``)
        tol2: scalar  #: (tolerance)^2: a sweep whose largest stretch correction over rest is under it is the last
        sweeps_tight: int  #: past this many sweeps a substep, only a flier that no finger holds sweeps on
        tol2_loose: scalar  #: (LOOSE_TOLERANCE x tolerance)^2: and then while a correction is over it
        residual: wp.array(dtype=scalar)  #: (slots,) the sweep's largest (correction / rest)^2 (else (1,))
        contact_gap: scalar  #: paper-paper contacts: the distance paper keeps from paper (its thickness), m
        contact_depth: scalar  #: deepest a particle may be behind a candidate's face and be pushed out, m
        contact_mu: scalar  #: Coulomb friction of paper on paper
        #: the tiled contact sweep's rows of a flier's triangles and edges (step_tiled.contact_table; else (1, 1))
        contact_rows: wp.array2d(dtype=int)
        #: a substep's sweeps launched one by one (paper-paper contacts, step.sweep_kernels): each
        #: flier's (done, along the current directions) and its last sweep's residual (else (1,))
        turn: wp.array(dtype=wp.vec2i)
        turn_last: wp.array(dtype=scalar)

    return GroupModel, GroupState, GroupControl, StepParams
