"""Host side of paper-paper collisions (``SimConfig(collisions=True)``), over every flier of every
grid shape at once, in two parts:

- before the step (:meth:`Collider.begin`): the contacts of the frame's sweeps. A box per flier
  from where it is to where its last frame's velocity takes it, grown by the paper's thickness
  and CANDIDATE_MARGIN, finds the fliers that may meet (an awake one near another, or folded);
  their particles' candidate triangles and their edges' candidate edges go to the step
  (kernels/paper_contact.py), whose groups with candidates then sweep in step, reading each
  other's particles between sweeps (solver.Solver._launch_in_contact).
- after each substep of a frame with contacts (:meth:`Contacts.substep_end`), and after the
  step (:meth:`Collider.finish`): the fail-safe (kernels/collide.py). A proximity push to half a
  thickness, then the continuous check of the straight-line motions since the substep's start
  (the frame's, in a frame without contacts): colliding particles move rigidly with their impact
  zones, and after MAX_ROUNDS whole fliers in contact go back to where they started. Once nothing
  collides, REPAIR_PASSES passes take the paper around the zones back toward its lengths, and
  the check runs again over the repaired motion.

The fliers' particles are copied into float64 arrays, flier-major, at the start and end of the
frame and before each sweep of a frame with contacts; only the active fliers' particles, edges
and triangles are handed to the narrow phases, and only particles that were pushed or put back
are written to the groups. A frame in which no two fliers come near and nothing is folded costs
the copies, the flier boxes and folded flags, two refits of the flier BVH and two read-backs of
the active flags.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import metrics
from .kernels import collide, paper_contact
from .kernels import grab as grab_kernels

MAX_ROUNDS = 32  #: rounds of the continuous check before whole fliers in contact go back to their start
REBUILD_FRAMES = 60  #: frames between rebuilds of the flier BVH (refitted in between)
#: m beyond the paper's thickness within which a particle and a triangle headed for each other (at
#: their velocities at the frame's start) become a contact of the frame's sweeps: what the motion
#: can differ from that in a frame (gravity's g dt^2 / 2 is 1.4 mm at 60 frames/s)
CANDIDATE_MARGIN = 0.003
#: after the impact zones, Jacobi passes of the stretch repair (collide.repair_accumulate): the
#: zones' rigid motions, the particles sent back and the pins hold still, the rest of the paper
#: takes its lengths back, and the check runs again over the repaired motion
REPAIR_PASSES = 10
NARROW_SETS = 4  #: active sets of fliers whose narrow-phase arrays and BVHs are kept, for each use
#: m: a zone whose pinned and held particles move apart by more than this goes back to its start
FIXED_APART = 1e-6


_UNKEYED = object()


def _arg_key(v):
    """A launch argument's part of a recorded launch's key: an array by identity, a number or a
    vector by value (_UNKEYED for anything else)."""
    if isinstance(v, wp.array):
        return id(v)
    if isinstance(v, (bool, int, float, np.integer, np.floating)):
        return type(v), v
    try:
        return type(v), tuple(v)
    except TypeError:
        return _UNKEYED


class _Launches:
    """The collider's launches, each recorded once (``wp.launch(record_cmd=True)``) and replayed
    while its kernel, dimensions and arguments (arrays by identity, numbers by value) are the
    same: a frame with contacts makes about a thousand launches, and on the CPU packing their
    arguments cost about as much as running them (the demo, 2026-12-21). Recorded launches keep
    their arrays alive: the collider drops them all (:meth:`clear`) when it lays its arrays out
    again, and those of a narrow-phase set it lets go (:meth:`forget`)."""

    LIMIT = 4096  #: recorded launches kept before all are dropped
    RECORD = True  #: False: every launch a plain wp.launch (tests compare the two)

    def __init__(self, device):
        self.device, self._cmds = device, {}

    def __call__(self, kernel, dim, inputs, outputs=()) -> None:
        key = (kernel, dim if isinstance(dim, int) else tuple(dim), *map(_arg_key, inputs), None,
               *map(_arg_key, outputs))
        if _UNKEYED in key or not self.RECORD:
            wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device)
            return
        entry = self._cmds.get(key)
        if entry is None:
            if len(self._cmds) >= self.LIMIT:
                self._cmds.clear()
            cmd = wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device, record_cmd=True)
            entry = self._cmds[key] = (cmd, inputs, outputs)
        entry[0].launch()

    def clear(self) -> None:
        self._cmds.clear()

    def forget(self, arrays: set) -> None:
        """Drop the recorded launches that read or write any of the arrays of ids ``arrays``."""
        for key in [k for k in self._cmds if any(type(a) is int and a in arrays for a in k)]:
            del self._cmds[key]


class Contacts:
    """The arrays the sweeps' paper-paper contacts read (kernels/types.py, GroupControl), over the
    collision stage's vertices, triangles and fliers; ``gid``: per group key, each slot's flier."""

    def __init__(self, collider, gid: dict):
        self.collider = collider
        self.gid = gid
        self.near_groups: tuple = ()  # keys of the groups with fliers that may touch paper this frame
        self.near, self.vstart = collider.near, collider.flier_vstart
        self.self_cand, self.face_cand = collider.self_cand, collider.face_cand
        self.cand, self.tris, self.tri_flier = collider.cand, collider.tris, collider.tri_flier
        self.estart, self.edges, self.edge_flier, self.ecand = (collider.flier_estart, collider.edges,
                                                                collider.edge_flier, collider.ecand)
        self.tstart, self.rcand = collider.flier_tstart, collider.rcand
        self.vert_flier, self.flier_z = collider.vert_flier, collider.flier_z
        self.x, self.q, self.w = collider.xs, collider.xq, collider.w

    def snapshot(self, start: bool = False) -> None:
        """Copy the particles of the groups in contact (``near_groups``: every candidate's flier
        is in one) for the next sweep to read (``start``: as the substep's start too, for the
        friction's slip)."""
        c = self.collider
        c._transfer(c.xs, keys=self.near_groups, sweeping=True)
        if start:
            wp.copy(c.xq, c.xs)

    def park(self, key, sweeping: bool) -> None:
        """Set aside the group ``key``'s fliers that sweep in contact this frame (``sweeping``:
        those of the candidates, Collider._sweep_candidates) or the others, so that a step kernel
        of the group runs only the rest (collide.park_fliers)."""
        c = self.collider
        _, state, slots, _, k, first = self._part(key)
        c.launch(collide.park_fliers, dim=k,
                 inputs=[c.sweeping, first, slots, int(sweeping)], outputs=[state.active])

    def unpark(self, key) -> None:
        """The group ``key``'s fliers set aside by :meth:`park` back to their states."""
        _, state, slots, _, k, _ = self._part(key)
        self.collider.launch(collide.unpark_fliers, dim=k, inputs=[slots],
                             outputs=[state.active])

    def _part(self, key) -> tuple:
        """The collider's part (Collider.parts) of the group ``key``."""
        return next(part for part in self.collider.parts if part[0].key == key)

    def substep_start(self, r: int) -> None:
        """Round ``r`` of the frame's substeps starts: the fail-safe after it checks the motion
        from here (from the frame's start in the first, which holds may have jumped from). Why
        every substep: checked every second one, the demo's worst stretch after 45 frames was
        38 % against 15 % (for 0.57 times the time, CPU, 2026-12-21)."""
        c = self.collider
        if r > 0:  # the last check left every particle in x1 as it is now
            wp.copy(c.x_sub, c.x1)
            c._check_from = c.x_sub

    def substep_end(self, last: bool) -> None:
        """A round of the frame's substeps is done: the fail-safe over its motion
        (:meth:`Collider.finish`), but for the last, whose check comes after the frame."""
        if not last:
            self.collider.finish()


def _ranges(starts: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """Concatenated ``arange(starts[f], starts[f + 1])`` for each f in ``ids``."""
    lo, hi = starts[ids], starts[ids + 1]
    n = hi - lo
    if n.sum() == 0:
        return np.zeros(0, dtype=np.int32)
    offs = np.repeat(lo - np.concatenate([[0], np.cumsum(n)[:-1]]), n)
    return (np.arange(n.sum()) + offs).astype(np.int32)


class Collider:
    """Collision state of a board; rebuilt when its fliers change."""

    def __init__(self, board):
        self.board = board
        self.version = -1
        self._active = self._rounds = 0
        self._narrow = {}
        self.launch = _Launches(board.device)

    # -------------------------------------------------------------------- layout
    def _rebuild(self) -> None:
        board = self.board
        d = board.device
        self.parts = []  # (group, its slots on the device, first vertex, flier count, first flier index)
        # per group key, the indices into its slots of all its fliers, and of those that sweep in
        # contact this frame (_sweep_candidates)
        self._every, self._picked, self._snapshots = {}, {}, {}
        self.launch.clear()
        tris, edges, tri_f, edge_f, vert_f = [], [], [], [], []
        sp, sl, su, pstart = [], [], [], [0]  # the stretch pairs (metrics.constraint_pairs), per flier
        vstart, tstart, estart = [0], [0], [0]
        self.owner = []  # flier index -> (group, slot)
        base = 0
        gid, nx, zf = {}, [], []
        for key, group in board.model.groups.items():
            slots = group.active_slots()
            ids = np.full(max(group.capacity, 1), -1, dtype=np.int32)
            ids[slots] = len(self.owner) + np.arange(len(slots))
            gid[key] = wp.array(ids, dtype=int, device=d)
            nx += [group.nx] * len(slots)
            zf += group.z_floor_host[slots].astype(np.float64).tolist()
            if len(slots) == 0:
                continue
            t_local, e_local = group.topology.triangles, group.topology.edges
            pl, prow, pone = metrics.constraint_pairs(group, unilateral=True)  # the same for each flier
            pone = pone.astype(np.int32)
            for i, slot in enumerate(slots.tolist()):
                f = len(self.owner)
                off = base + i * group.n
                sp.append(pl + off)
                sl.append(group.rest_host[prow, slot].astype(np.float64))
                su.append(pone)
                pstart.append(pstart[-1] + len(pl))
                tris.append(t_local + off)
                edges.append(e_local + off)
                tri_f.append(np.full(len(t_local), f, np.int32))
                edge_f.append(np.full(len(e_local), f, np.int32))
                vert_f.append(np.full(group.n, f, np.int32))
                vstart.append(off + group.n)
                tstart.append(tstart[-1] + len(t_local))
                estart.append(estart[-1] + len(e_local))
                self.owner.append((group, slot))
            self.parts.append((group, board.state.groups[key], wp.array(slots.astype(np.int32), dtype=int, device=d),
                               base, len(slots), len(self.owner) - len(slots)))
            self._every[key] = wp.array(np.arange(len(slots), dtype=np.int32), dtype=int, device=d)
            base += len(slots) * group.n
        self.n_fliers = len(self.owner)
        self._index = {(group.key, slot): f for f, (group, slot) in enumerate(self.owner)}
        self.n_verts = base
        self.vstart, self.tstart, self.estart = (np.asarray(a, dtype=np.int64) for a in (vstart, tstart, estart))
        cat = lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape, np.int32)  # noqa: E731
        self.pstart = np.asarray(pstart, dtype=np.int64)
        self.spairs = wp.array(cat(sp, (0, 2)).astype(np.int32), dtype=wp.vec2i, device=d)
        self.srest = wp.array(np.concatenate(sl) if sl else np.zeros(0), dtype=wp.float64, device=d)
        self.sone = wp.array(cat(su, 0), dtype=int, device=d)
        self.tris = wp.array(cat(tris, (0, 3)).astype(np.int32), dtype=wp.vec3i, device=d)
        self.edges = wp.array(cat(edges, (0, 2)).astype(np.int32), dtype=wp.vec2i, device=d)
        self.tri_flier = wp.array(cat(tri_f, 0), dtype=int, device=d)
        self.edge_flier = wp.array(cat(edge_f, 0), dtype=int, device=d)
        self.vert_flier = wp.array(cat(vert_f, 0), dtype=int, device=d)
        self.flier_vstart = wp.array(self.vstart.astype(np.int32), dtype=int, device=d)
        nv, nf = max(self.n_verts, 1), max(self.n_fliers, 1)
        self.x0 = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.x1 = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.w = wp.zeros(nv, dtype=wp.float64, device=d)
        self.stopped = wp.zeros(nv, dtype=int, device=d)
        self.changed = wp.zeros(nv, dtype=int, device=d)
        self.box_lo = wp.zeros(nf, dtype=wp.vec3, device=d)
        self.box_hi = wp.zeros(nf, dtype=wp.vec3, device=d)
        self.moving = wp.zeros(nf, dtype=int, device=d)
        self.folded = wp.zeros(nf, dtype=int, device=d)
        self.active = wp.zeros(nf, dtype=int, device=d)
        self.sweeping = wp.zeros(nf, dtype=int, device=d)  # the fliers that sweep in contact this frame
        self.touched = wp.zeros(nf, dtype=int, device=d)
        self.held_back = wp.zeros(nf, dtype=int, device=d)  # fliers the frame's checks moved with zones or sent back
        self.hits = wp.zeros(1, dtype=int, device=d)
        self.dbox = wp.zeros(6, dtype=float, device=d)  # the box of the triangles a round moved (collide.dirty_box)
        self._empty_box = wp.array(np.asarray(collide.EMPTY_BOX, dtype=np.float32), dtype=float, device=d)
        self.counts = wp.zeros(3, dtype=int, device=d)  # particles pushed, stopped and moved in zones this frame
        self._narrow = {}
        self.toi = wp.full(nv, 1.0e30, dtype=wp.float64, device=d)
        self.dirty = wp.zeros(nv, dtype=int, device=d)
        self.flier_bvh = None  # built on the first frame's boxes (a tree built on empty boxes stays bad)
        self._bvh_age = 0
        # the sweeps' contacts (kernels/paper_contact.py)
        self.v0 = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.cand = wp.full((nv, paper_contact.MAX_CANDIDATES), -1, dtype=int, device=d)
        self.ecand = wp.full((max(self.edges.shape[0], 1), paper_contact.MAX_CANDIDATES), -1, dtype=int, device=d)
        self.flier_estart = wp.array(self.estart.astype(np.int32), dtype=int, device=d)
        self.flier_tstart = wp.array(self.tstart.astype(np.int32), dtype=int, device=d)
        self.rcand = wp.full((max(self.tris.shape[0], 1), paper_contact.MAX_CANDIDATES), -1, dtype=int, device=d)
        self.rcount = wp.zeros(max(self.tris.shape[0], 1), dtype=int, device=d)
        self.near = wp.zeros(nf, dtype=int, device=d)
        self.self_cand = wp.zeros(nf, dtype=int, device=d)  # fliers with candidates of their own paper
        self.face_cand = wp.zeros(nf, dtype=int, device=d)  # fliers whose triangles or edges have candidates
        self.wake = wp.zeros(nf, dtype=int, device=d)
        # impact zones (collide.zone_*): labels, roots, the step's end positions, per-root sums
        self.zone = wp.zeros(nv, dtype=int, device=d)
        self.root = wp.zeros(nv, dtype=int, device=d)
        self.zoned = wp.zeros(nv, dtype=int, device=d)
        self.x_step = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.r_dx = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.r_count = wp.zeros(nv, dtype=int, device=d)
        self.z_mass = wp.zeros(nv, dtype=wp.float64, device=d)
        self.z_mx = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.z_mv = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.z_ang = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.z_inertia = wp.zeros(nv, dtype=wp.mat33d, device=d)
        self.z_members = wp.zeros(nv, dtype=int, device=d)
        self.z_fixed = wp.zeros(nv, dtype=int, device=d)
        self.z_fixed_move = wp.zeros(nv, dtype=wp.vec3d, device=d)
        self.z_out = wp.zeros(nv, dtype=int, device=d)
        self.z_changed = wp.zeros(1, dtype=int, device=d)
        self.z_split = wp.zeros(nv, dtype=int, device=d)
        self.pairs = wp.zeros(max(4 * nv, 1), dtype=wp.vec4i, device=d)
        self.xs = wp.zeros(nv, dtype=wp.vec3d, device=d)  # the sweeps' copy (Contacts.snapshot)
        self.xq = wp.zeros(nv, dtype=wp.vec3d, device=d)  # and the substep's start
        self.x_sub = wp.zeros(nv, dtype=wp.vec3d, device=d)  # every particle at the substep's start (the fail-safe's)
        self._check_from = self.x0
        self.flier_nx = wp.array(np.asarray(nx or [1], dtype=np.int32), dtype=int, device=d)
        self.flier_z = wp.array(np.asarray(zf or [0.0], dtype=np.float64), dtype=wp.float64, device=d)
        self._candidates = 0
        self._saved, self._may_retry, self.retry = None, False, False  # a frame stepped again (finish)
        self.x_last = wp.zeros(nv, dtype=wp.vec3d, device=d)  # the last frame's start (frame_velocity)
        self._last_frame = -2
        self.contacts = Contacts(self, gid)
        board.control.set_contacts(self.contacts)
        self.version = board.model.version

    def _transfer(self, x, with_w: bool = False, keys=None, sweeping: bool = False) -> None:
        """Copy the particles of every group (or of the groups ``keys``; with ``sweeping``, of
        their fliers that sweep in contact this frame only) into ``x`` (and their inverse masses
        into ``self.w``)."""
        picks = self._picked if sweeping else self._every
        for group, state, slots, base, k, _ in self.parts:
            if (keys is not None and group.key not in keys) or group.key not in picks:
                continue
            if sweeping:  # a sweep's copy: the same launch every sweep of the frame, recorded
                key = (group.key, x.ptr, with_w)
                cmd = self._snapshots.get(key)
                if cmd is None:
                    cmd = self._snapshots[key] = self._gather(group, state, slots, picks[group.key], base, with_w, x,
                                                              record=True)
                cmd.launch()
            else:
                self._gather(group, state, slots, picks[group.key], base, with_w, x)

    def _gather(self, group, state, slots, pick, base, with_w: bool, x, record: bool = False):
        """Launch (or with ``record``, return as a wp.Launch to replay) the copy of the ``pick``
        fliers of ``group`` into ``x`` (collide.transfer_kernels)."""
        gather = collide.transfer_kernels(group.scalar)[0]
        return wp.launch(gather, dim=(group.n, pick.shape[0]), device=self.board.device,
                         inputs=[state.pos, group.inv_mass, slots, pick, base, int(with_w)], outputs=[x, self.w],
                         record_cmd=record)

    # -------------------------------------------------------------------- per frame
    def begin(self) -> None:
        """Before the step: remember where every particle starts the frame, and find the
        contacts of the frame's sweeps (kernels/paper_contact.py): fliers whose boxes, from
        where they are to where their velocities take them in the frame, come within the
        paper's thickness and CANDIDATE_MARGIN of another's (or that are folded) hand their
        particles' candidate triangles to the step. Reads back the active flags."""
        board = self.board
        if self.version != board.model.version:
            self._rebuild()
        self._rounds, self._active = 0, 0
        if not self.n_fliers:
            return
        self.counts.zero_()
        self.held_back.zero_()
        self._check_from = self.x0  # the fail-safe's motion starts at the frame's start (Contacts.substep_start)
        self._transfer(self.x0)  # the frame's start, for the continuous check (a hold may jump from it)
        glide = board.config.model == "paper"  # as the solver's frame sets them (solver._GroupPlan)
        for group, state, slots, base, k, _ in self.parts:
            # the fingers' holds first (the frame does them again, to the same values): a held
            # particle's velocity is then its glide to the finger's target over the frame
            grab_kernels.launch_hold(board.control.groups[group.key], state, group.substeps if glide else 0)
            motion = collide.transfer_kernels(group.scalar)[2]
            self.launch(motion, dim=(group.n, k),
                        inputs=[state.pos, state.prev, group.inv_mass, slots, base, 1.0 / group.h],
                        outputs=[self.v0, self.w])
        dt = board.config.dt
        if self._last_frame == board.frame - 1:
            self.launch(paper_contact.frame_velocity, dim=self.n_verts, inputs=[self.x0, self.w, dt],
                        outputs=[self.x_last, self.v0])
        else:
            wp.copy(self.x_last, self.x0)
        self._last_frame = board.frame
        self.contacts.near_groups = ()
        if self._candidates:  # last frame's
            self.cand.fill_(-1)
            self.ecand.fill_(-1)
            self.rcand.fill_(-1)
            self.rcount.zero_()
            self.near.zero_()
            self.self_cand.zero_()
            self.face_cand.zero_()
            self._candidates = 0
        margin = board.config.thickness + CANDIDATE_MARGIN
        self.launch(paper_contact.predict, dim=self.n_verts, inputs=[self.x0, self.v0, dt], outputs=[self.x1])
        self.folded.zero_()
        self.launch(collide.flier_boxes, dim=self.n_fliers, inputs=[self.x0, self.x1, self.flier_vstart, margin],
                    outputs=[self.box_lo, self.box_hi, self.moving])
        self._flag_folded(self.x0)
        for group, state, slots, base, k, first in self.parts:  # awake paper can move this frame
            self.launch(paper_contact.flag_awake, dim=k, inputs=[state.active, slots, first],
                        outputs=[self.moving])
        self._flier_tree()
        self.active.zero_()
        self.launch(collide.flag_active, dim=self.n_fliers,
                    inputs=[self.flier_bvh.id, self.box_lo, self.box_hi, self.moving, self.folded],
                    outputs=[self.active])
        act = np.flatnonzero(self.active.numpy())
        if len(act):
            self._sweep_candidates(act)
        # a frame without contacts in which paper moves: its start, should its motion collide
        self._may_retry = not self.contacts.near_groups and bool(self.moving.numpy().any())
        if self._may_retry:
            self._save_state()

    def _sweep_candidates(self, act: np.ndarray) -> None:
        """The sweeps' candidates (kernels/paper_contact.py) of the fliers ``act``, moving from
        ``x0`` to ``x1``, and the groups they are in (``contacts.near_groups``); paper that moving
        paper would touch wakes up."""
        board, d = self.board, self.board.device
        dt = board.config.dt
        margin = board.config.thickness + CANDIDATE_MARGIN
        n = self._narrow_arrays(act, "sweeps")
        self.launch(collide.triangle_boxes, dim=n["tris"].shape[0],
                    inputs=[self.x0, self.x1, self.tris, n["tris"], margin], outputs=[n["lo"], n["hi"]])
        if "bvh" in n:
            n["bvh"].refit()
        else:
            n["bvh"] = wp.Bvh(n["lo"], n["hi"])
        self.launch(collide.edge_boxes, dim=n["edges"].shape[0],
                    inputs=[self.x0, self.x1, self.edges, n["edges"], margin], outputs=[n["elo"], n["ehi"]])
        if "edge_bvh" in n:
            n["edge_bvh"].refit()
        else:
            n["edge_bvh"] = wp.Bvh(n["elo"], n["ehi"])
        self.wake.zero_()
        self.launch(paper_contact.find_edge_candidates, dim=n["edges"].shape[0],
                    inputs=[self.x0, self.x1, self.w, self.edges, n["edges"], self.edge_flier, self.folded,
                            self.flier_vstart, self.flier_nx, self.flier_z, n["edge_bvh"].id, n["elo"], n["ehi"],
                            margin, board.config.thickness],
                    outputs=[self.ecand, self.near, self.self_cand, self.face_cand])
        self.launch(paper_contact.find_candidates, dim=n["verts"].shape[0],
                    inputs=[self.x0, self.x1, self.v0, dt, n["verts"], self.vert_flier, self.tris, n["tris"],
                            self.tri_flier, self.folded, board.config.sleep_speed, self.flier_vstart, self.flier_nx,
                            self.flier_z,
                            n["bvh"].id, margin, board.config.thickness],
                    outputs=[self.cand, self.near, self.wake, self.rcand, self.rcount, self.self_cand, self.face_cand])
        self._candidates = 1
        wp.copy(self.sweeping, self.active)  # act's flags, which the checks after each substep overwrite
        self._picked = {}
        self._snapshots = {}  # the sweeps' copies of the picked fliers, recorded on first use (_transfer)
        for group, _, _, _, k, first in self.parts:
            local = act[(act >= first) & (act < first + k)] - first
            if len(local):
                self._picked[group.key] = wp.array(local.astype(np.int32), dtype=int, device=d)
        self.contacts.near_groups = tuple(dict.fromkeys(self.owner[f][0].key for f in act))
        for group, state, slots, base, k, first in self.parts:
            self.launch(collide.wake_touched, dim=k, inputs=[self.wake, first, slots],
                        outputs=[state.active, state.rest_frames])

    #: a group's state arrays that a frame writes (state.GroupState)
    STATE_ARRAYS = ("pos", "prev", "carry", "active", "rest_frames", "health", "strained", "creases",
                    "crease_force", "creased")

    def _save_state(self) -> None:
        """Copy the state (every group's arrays that a frame writes, and the clock) so that a
        frame whose motion collides can be stepped again (:meth:`finish`)."""
        state = self.board.state
        if self._saved is None:
            self._saved = {key: {a: wp.empty_like(getattr(gs, a)) for a in self.STATE_ARRAYS}
                           for key, gs in state.groups.items()}
            self._saved["clock"] = wp.empty_like(state.clock)
        for key, gs in state.groups.items():
            for a, buf in self._saved[key].items():
                wp.copy(buf, getattr(gs, a))
        wp.copy(self._saved["clock"], state.clock)

    def _restore_state(self) -> None:
        state = self.board.state
        for key, gs in state.groups.items():
            for a, buf in self._saved[key].items():
                wp.copy(getattr(gs, a), buf)
        wp.copy(state.clock, self._saved["clock"])

    def _flag_folded(self, x0) -> None:
        """Flag the fliers with a triangle facing away from the viewer or edge-on at ``x0`` or at
        ``x1`` (collide.flag_folded): they can fold onto themselves, and their own pairs count."""
        self.launch(collide.flag_folded, dim=self.tris.shape[0], inputs=[x0, self.x1, self.tris, self.tri_flier],
                    outputs=[self.folded])

    def _flier_tree(self) -> None:
        """The flier BVH over the current boxes: refitted, and rebuilt every REBUILD_FRAMES calls
        as fliers wander."""
        if self.flier_bvh is None or self._bvh_age >= REBUILD_FRAMES:
            self.flier_bvh, self._bvh_age = wp.Bvh(self.box_lo, self.box_hi), 0
        else:
            self.flier_bvh.refit()
            self._bvh_age += 1

    def finish(self) -> None:
        """After the step, or after a substep of a frame with contacts (:meth:`Contacts.substep_end`):
        push, check and move impact zones until no paper passes through paper
        (kernels/collide.py), over the motion from where the frame (or the substep) started.

        Reads back only the active flags and, per round of the continuous check, its hit
        count; the statistics stay on the device until :attr:`stats` is read."""
        self.retry = False
        if not self.n_fliers:
            return
        x0 = self._check_from
        # a check after an earlier one of the frame: only the groups in contact moved since
        later = x0 is self.x_sub
        board = self.board
        gap = max(0.5 * board.config.thickness, 1e-6)
        single = int(board.config.precision == "float32")
        bounds = wp.vec3d(board.size[0], board.size[1], board.config.depth)
        # (after an earlier check only the fliers that sweep in contact moved: the rest are set aside)
        self._transfer(self.x1, with_w=not later, keys=self.contacts.near_groups if later else None, sweeping=later)
        nf = self.n_fliers
        for a in (self.folded, self.active, self.touched, self.stopped, self.changed, self.zoned):
            a.zero_()
        self.launch(collide.flier_boxes, dim=nf, inputs=[x0, self.x1, self.flier_vstart, gap],
                    outputs=[self.box_lo, self.box_hi, self.moving])
        self._flag_folded(x0)
        self._flier_tree()
        self.launch(collide.flag_active, dim=nf,
                    inputs=[self.flier_bvh.id, self.box_lo, self.box_hi, self.moving, self.folded],
                    outputs=[self.active])
        act = np.flatnonzero(self.active.numpy())
        self._active = max(self._active, len(act))
        if len(act) == 0:
            return
        n = self._narrow_arrays(act, "check")
        vert_ids, tri_ids, edge_ids = n["verts"], n["tris"], n["edges"]
        nv, nt, ne = vert_ids.shape[0], tri_ids.shape[0], edge_ids.shape[0]

        def boxes():
            self.launch(collide.triangle_boxes, dim=nt, inputs=[x0, self.x1, self.tris, tri_ids, gap],
                        outputs=[n["lo"], n["hi"]])
            self.launch(collide.edge_boxes, dim=ne, inputs=[x0, self.x1, self.edges, edge_ids, gap],
                        outputs=[n["elo"], n["ehi"]])

        def bvhs():
            boxes()
            if "bvh" in n:
                n["bvh"].refit()
                n["edge_bvh"].refit()
            else:
                n["bvh"], n["edge_bvh"] = wp.Bvh(n["lo"], n["hi"]), wp.Bvh(n["elo"], n["ehi"])

        # 1. proximity
        bvhs()
        self.launch(collide.proximity_push, dim=nv,
                    inputs=[x0, self.x1, self.w, vert_ids, self.vert_flier, self.tris, tri_ids, self.tri_flier,
                            self.folded, n["bvh"].id, gap, bounds],
                    outputs=[n["pushed"], self.changed, self.touched, self.counts])
        self.launch(collide.write_pushed, dim=nv, inputs=[vert_ids, n["pushed"], single], outputs=[self.x1])
        # 2-3. continuous check and impact zones, until nothing collides
        zoned = False
        repaired = False
        wp.copy(self.x_step, self.x1)
        self.launch(collide.zone_reset, dim=nv, inputs=[vert_ids], outputs=[self.zone])
        for rounds in range(1, 10 * MAX_ROUNDS):
            bvhs()
            self.hits.zero_()
            first = int(rounds == 1)
            if not first:  # where the last round moved paper
                wp.copy(self.dbox, self._empty_box)
                self.launch(collide.dirty_box, dim=nt, inputs=[self.tris, tri_ids, self.dirty, n["lo"], n["hi"]],
                            outputs=[self.dbox])
            self.launch(collide.vertex_face_ccd, dim=nv,
                        inputs=[x0, self.x1, vert_ids, self.vert_flier, self.tris, tri_ids, self.tri_flier,
                                self.folded, n["bvh"].id, gap, self.dirty, first, self.dbox],
                        outputs=[self.toi, self.touched, self.hits, self.pairs])
            self.launch(collide.edge_edge_ccd, dim=ne,
                        inputs=[x0, self.x1, self.edges, edge_ids, self.edge_flier, self.folded, n["edge_bvh"].id,
                                n["elo"], n["ehi"], self.dirty, first],
                        outputs=[self.toi, self.touched, self.hits, self.pairs])
            self.launch(collide.edge_face_crossings, dim=ne,
                        inputs=[x0, self.x1, self.edges, edge_ids, self.edge_flier, self.tris, tri_ids,
                                self.tri_flier, self.folded, n["bvh"].id, n["elo"], n["ehi"], self.dirty, first,
                                self.dbox],
                        outputs=[self.toi, self.touched, self.hits, self.pairs])
            self._rounds = max(self._rounds, rounds)
            hits = int(self.hits.numpy()[0])
            if hits == 0:
                if zoned and not repaired:
                    repaired = True
                    self.dirty.zero_()
                    for _ in range(REPAIR_PASSES):
                        self.launch(collide.repair_accumulate, dim=n["pairs"].shape[0],
                                    inputs=[n["pairs"], self.spairs, self.srest, self.sone, self.x1, self.w,
                                            self.stopped, self.zoned], outputs=[self.r_dx, self.r_count])
                        self.launch(collide.repair_apply, dim=nv,
                                    inputs=[vert_ids, self.r_dx, self.r_count, bounds, single],
                                    outputs=[self.x1, self.changed, self.dirty])
                    self._flag_folded(x0)
                    continue
                break
            if self._may_retry:
                # a frame stepped without contacts whose motion collides: step it again from its
                # start with the contacts that this motion meets, checked after every substep
                self._may_retry = False
                self._restore_state()  # x1 still holds the motion's end (no round has responded yet)
                self._flag_folded(x0)
                self._sweep_candidates(act)
                self.retry = True
                return
            if rounds < MAX_ROUNDS and hits <= self.pairs.shape[0]:
                self.dirty.zero_()
                self._zones(x0, vert_ids, hits, single, bounds)
                zoned = True
                self.toi.fill_(1.0e30)
                self._flag_folded(x0)
                continue
            # slow to settle (or more pairs than the zones' list holds): the colliding particles,
            # after MAX_ROUNDS every particle of every flier in contact, go back to their start
            if rounds >= MAX_ROUNDS:
                self.launch(collide.stop_fliers, dim=nv,
                            inputs=[vert_ids, self.vert_flier, self.touched], outputs=[self.toi])
            self.dirty.zero_()
            self.launch(collide.send_back, dim=nv, inputs=[vert_ids, x0, single, self.toi],
                        outputs=[self.x1, self.stopped, self.changed, self.dirty, self.counts])
            # sending some particles back and not their neighbours can fold a flat flier onto
            # itself: flag it again, so that the next round tests its own pairs too
            self._flag_folded(x0)
        else:
            raise RuntimeError("collision fail-safe did not settle")  # unreachable: fliers at their start cannot collide
        if zoned:
            self.launch(collide.count_flags, dim=nv, inputs=[self.zoned, vert_ids, 2], outputs=[self.counts])
        self.launch(collide.flag_held_back, dim=nv, inputs=[vert_ids, self.vert_flier, self.zoned, self.stopped],
                    outputs=[self.held_back])
        for group, state, slots, base, k, first in self.parts:
            scatter = collide.transfer_kernels(group.scalar)[1]
            self.launch(scatter, dim=(group.n, k),
                        inputs=[x0, self.x1, self.stopped, self.zoned, self.changed, slots, base,
                                1 if later else group.substeps],
                        outputs=[state.pos, state.prev])
            self.launch(collide.wake_touched, dim=k, inputs=[self.touched, first, slots],
                        outputs=[state.active, state.rest_frames])

    def _zones(self, x0, vert_ids, hits: int, single: int, bounds) -> None:
        """Join the round's ``hits`` colliding pairs into the impact zones and move every zone of
        two or more particles rigidly from where they started (``x0``; collide.zone_*); where
        the pairs join no zones that were apart, the zones that still collide go back to
        ``x0`` instead."""
        nv = vert_ids.shape[0]
        grew = False
        while True:
            self.z_changed.zero_()
            self.launch(collide.zone_join, dim=hits, inputs=[self.pairs, hits], outputs=[self.zone, self.z_changed])
            if int(self.z_changed.numpy()[0]) == 0:
                break
            grew = True
        self.launch(collide.zone_flatten, dim=nv, inputs=[vert_ids, self.zone], outputs=[self.root])
        if not grew:  # the round's pairs are all inside zones that still collide: those go back
            self.z_out.zero_()
            self.launch(collide.zone_mark_back, dim=nv, inputs=[vert_ids, self.root, self.toi],
                        outputs=[self.z_out])
            self.launch(collide.zone_back, dim=nv, inputs=[vert_ids, self.root, self.z_out, x0, single],
                        outputs=[self.x1, self.stopped, self.changed, self.dirty, self.counts])
            return
        for a in (self.z_mass, self.z_mx, self.z_mv, self.z_ang, self.z_inertia, self.z_members, self.z_fixed,
                  self.z_fixed_move, self.z_out):
            a.zero_()
        self.launch(collide.zone_sums, dim=nv, inputs=[vert_ids, self.root, x0, self.x_step, self.w],
                    outputs=[self.z_mass, self.z_mx, self.z_mv, self.z_members, self.z_fixed, self.z_fixed_move])
        self.launch(collide.zone_moments, dim=nv,
                    inputs=[vert_ids, self.root, x0, self.x_step, self.w, self.z_mass, self.z_mx, self.z_members],
                    outputs=[self.z_ang, self.z_inertia])
        self.launch(collide.zone_move, dim=nv,
                    inputs=[vert_ids, self.root, x0, self.w, self.z_mass, self.z_mx, self.z_mv, self.z_members,
                            self.z_fixed, self.z_ang, self.z_inertia, self.z_fixed_move, self.x_step, bounds, single],
                    outputs=[self.x1, self.zoned, self.changed, self.dirty, self.z_out])
        self.launch(collide.zone_inside, dim=nv,
                    inputs=[vert_ids, self.root, self.z_members, self.z_out, x0, self.w, single],
                    outputs=[self.x1])
        self.z_split.zero_()  # a zone whose pins and holds move apart goes back (collide.zone_fixed_apart)
        self.launch(collide.zone_fixed_apart, dim=nv,
                    inputs=[vert_ids, self.root, x0, self.x_step, self.w, self.z_members, self.z_fixed,
                            self.z_fixed_move, FIXED_APART], outputs=[self.z_split])
        self.launch(collide.zone_back, dim=nv, inputs=[vert_ids, self.root, self.z_split, x0, single],
                    outputs=[self.x1, self.stopped, self.changed, self.dirty, self.counts])

    def _narrow_arrays(self, act: np.ndarray, use: str) -> dict:
        """Index lists, boxes and BVHs of the narrow phase for active fliers ``act``, kept for the
        last NARROW_SETS active sets of each ``use`` ("sweeps": the contacts' candidates, "check":
        the continuous check), whose BVHs are then refitted, not rebuilt: in the demo the active
        set of the checks changes from one substep to the next and back."""
        key = act.tobytes()
        sets = self._narrow.setdefault(use, {})
        if key in sets:
            sets[key] = sets.pop(key)  # the most recent last
            return sets[key]
        d = self.board.device
        if len(sets) >= NARROW_SETS:  # the oldest set goes, and the launches that read its arrays
            old = sets.pop(next(iter(sets)))
            self.launch.forget({id(a) for a in old.values() if isinstance(a, wp.array)})
        n = {"key": key,
             "verts": wp.array(_ranges(self.vstart, act), dtype=int, device=d),
             "tris": wp.array(_ranges(self.tstart, act), dtype=int, device=d),
             "edges": wp.array(_ranges(self.estart, act), dtype=int, device=d),
             "pairs": wp.array(_ranges(self.pstart, act), dtype=int, device=d)}
        nt, ne = n["tris"].shape[0], n["edges"].shape[0]
        n["lo"], n["hi"] = wp.zeros(nt, dtype=wp.vec3, device=d), wp.zeros(nt, dtype=wp.vec3, device=d)
        n["elo"], n["ehi"] = wp.zeros(ne, dtype=wp.vec3, device=d), wp.zeros(ne, dtype=wp.vec3, device=d)
        n["pushed"] = wp.zeros(n["verts"].shape[0], dtype=wp.vec3d, device=d)
        sets[key] = n
        return n

    def held_back_fliers(self) -> set:
        """The collision indices of the fliers that the last frame's checks moved with impact zones
        or sent back (reads the flags back)."""
        if not self._active:
            return set()
        return set(np.flatnonzero(self.held_back.numpy()).tolist())

    def flier_index(self, flier) -> int:
        """The collision index of ``flier`` (its place in ``owner``)."""
        return self._index[(flier.key, flier.slot)]

    @property
    def stats(self) -> dict:
        """The last frame's collision work (reads its three counters back from the device)."""
        pushed, stopped, zoned = (int(c) for c in self.counts.numpy()) if self._active else (0, 0, 0)
        return {"active": self._active, "rounds": self._rounds, "stopped": stopped, "pushed": pushed, "zoned": zoned}
