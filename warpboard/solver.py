"""The solver: ``Solver.step(model, state, control, dt)`` runs one frame of every group of fliers.

A frame is, per group: the fingers' hold (kernels/grab.py), the step kernel of the group's design
(the stages of kernels/frame.py, in one launch), the shape checks (kernels/shape_checks.py); then
the clock. Designs (``SimConfig.kernel``):

- ``generic`` (kernels/step.py): a thread per flier in memory; every scene; the CPU's design.
- ``unrolled`` (kernels/step_unrolled.py): a thread per flier in registers, generated per grid
  shape (grids of up to 64 particles, float32 Gauss-Seidel; the paper model, its bending solve
  and long-range attachments too).
- ``tiled`` (kernels/step_tiled.py): a block per flier in shared memory (float32 Gauss-Seidel,
  grids of up to 1024 particles, the bending solve and long-range attachments too); the air's
  impulse is a thread-per-particle launch before it.
- ``auto``: on CUDA the fastest that applies, by the figures in benchmarks/RESULTS.md: for the
  paper model, tiled (in either order, at every count: on an H100, 2026-12-21, 7x7 fliers took
  20.8 and 152 ms a frame at 1,000 and 100,000 on the unrolled kernel, 2.75 and 45.6 on the tiled
  one); for the chords with ``solver="colored"``, tiled for
  groups of at most AUTO_TILED_MAX_FLIERS fliers (any number for grids over 64 particles), else
  unrolled where it applies, else generic; on the CPU, generic.

On CUDA the frame is captured as a graph and replayed while nothing it depends on has changed
(the model's and the control's ``version``, the settings): a finger dragging a flier or a new
wind only writes the control's buffers, and the graph replays them. ``capture_count`` counts the
captures.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .config import LOOSE_TOLERANCE
from .kernels import crease
from .kernels import grab as grab_kernels
from .kernels import shape_checks, step_tiled, step_unrolled
from .kernels import sleep as sleep_kernels
from .kernels.frame import StepFlags
from .kernels.step import advance_clock, projections, step_kernel, sweep_kernels
from .kernels.types import group_structs, vec_types
from .kernels.wind import wind_particles_kernel
from .state import creasing_families

#: On CUDA, ``kernel="auto"`` runs the tiled kernel for groups of at most this many fliers where
#: the unrolled one applies too, and the unrolled one above. H100, 7x7 fliers in wind at the
#: seed's quality (2026-12-14, benchmarks/RESULTS.md, section 2): the unrolled kernel since its
#: branch-free sweep takes a flat 0.20-0.21 ms from 100 to 10,000 fliers; the tiled one takes
#: 0.079-0.087 ms at 1,000 and 0.365 ms at 10,000, about linear in the count, so the two cross
#: near 4,500. The crossing is interpolated, from runs of neighbouring commits.
AUTO_TILED_MAX_FLIERS = 4500

#: a frame with paper-paper contacts runs the tiled design cut at its sweeps where the group's
#: other frames run tiled (the contacts' stage in the generic design's order, a lane per particle
#: and per row of step_tiled.contact_table: the same bits); False: the generic design's split
#: kernels (a thread per flier), as every contact frame ran before 2026-12-21
#: (benchmarks/collisions.py --contact-designs compares)
TILED_CONTACTS = True

#: paper-paper contacts (SimConfig.collisions): a particle further behind a candidate triangle's
#: face than this share of the group's smallest cell side is left to the continuous check
CONTACT_DEPTH_CELLS = 0.5


def designs(nx: int, ny: int, config, cuda: bool, carried: bool = False, families=None) -> tuple[bool, bool, bool]:
    """Which step kernels a group of ``nx * ny`` fliers (``carried``: with the compensated Verlet
    step) may run: ``(unrolled, tiled, always tiled)``. ``kernel="auto"`` picks on CUDA only: for
    the paper model (families with a bending solve), the tiled kernel in either order wherever it
    applies; for the chords, the tiled kernel with ``solver="colored"`` (always, where the unrolled
    kernel does not apply), else the unrolled one, else the generic one. On the CPU, "auto" is the
    generic kernel."""
    from .families import families_for

    auto = config.kernel == "auto" and cuda
    paper = any(f.linear for f in (families_for(config) if families is None else families))
    unrolled = (config.kernel == "unrolled" or auto) and step_unrolled.supports(nx, ny, config)
    tiled = ((config.kernel == "tiled" or (auto and (config.solver == "colored" or paper)))
             and step_tiled.supports(nx, ny, config, carried, families))
    return unrolled, tiled, tiled and (config.kernel == "tiled" or not unrolled or (auto and paper))


class _GroupPlan:
    """What a frame launches for one group: its structs, design and kernel (``contacts``: the
    frame cut at its sweeps with the paper-paper contacts, for frames in which its fliers may
    touch paper: tiled where the scene's design for the group is, else generic; else the design
    the scene picks, for the others)."""

    def __init__(self, solver, key, model, state, control, contacts: bool = False):
        cfg = solver.config
        gm, gs, gc = model.groups[key], state.groups[key], control.groups[key]
        self.model, self.state, self.control = gm, gs, gc
        sc = gm.scalar
        _, _, _, StepParams = group_structs(sc)
        _, vec3, _ = vec_types(sc)
        topo = gm.topology
        self.flags = StepFlags(
            has_wind=control.air is not None,
            jacobi=cfg.solver == "jacobi",
            xpbd=any(f.keeps_multiplier for f in topo.families),
            long_range=cfg.long_range,
            paper_attach=cfg.long_range and cfg.model == "paper",
            sleeping=solver.sleeping(control),
            precision=cfg.precision,
            carried=gs.carried,
            primal=any(f.linear for f in topo.families),
            converge=cfg.tolerance > 0.0,
            creases=gs.creasing,
            contacts=contacts,
        )
        self.families = projections(topo.families, sc)
        self.glide = cfg.model == "paper"  # fingers lead the paper over the substeps (grab.glide_particles)
        h = gm.h
        p = StepParams()
        p.substeps, p.iterations, p.h = gm.substeps, cfg.iterations, h
        p.damp = math.exp(-cfg.damping * h)
        g = cfg.gravity
        p.accel_h2 = vec3(g[0] * h * h, g[1] * h * h, (g[2] - cfg.push) * h * h)
        p.max_move = cfg.max_speed * h
        p.friction = cfg.friction
        p.omega = cfg.relaxation
        alpha = [f.compliance / (h * h) for f in topo.families for _ in range(f.rest_count())]
        p.alpha = wp.array(np.asarray(alpha or [0.0], dtype=gm.np_dtype), dtype=sc, device=gm.device)
        p.sleep_move2 = (cfg.sleep_speed * h) ** 2
        p.sleep_frames = cfg.sleep_frames
        p.sweeps_max = cfg.sweep_limit if self.flags.converge else cfg.iterations
        p.tol2 = (cfg.tolerance * cfg.tolerance)
        p.sweeps_tight = cfg.sweep_tight if self.flags.converge else cfg.iterations
        p.tol2_loose = (LOOSE_TOLERANCE * cfg.tolerance) ** 2
        if contacts:
            # sweeps in paper contact stop at the tight tolerance's count (config.TIGHT_SWEEPS):
            # each is a launch and a copy whether or not a flier still sweeps, and more of them
            # pressed harder against the contacts
            p.sweeps_max = p.sweeps_tight
        p.residual = wp.zeros(gm.capacity if self.flags.converge else 1, dtype=sc, device=gm.device)
        p.contact_gap, p.contact_mu = cfg.thickness, cfg.paper_friction
        cells = gm.cell_host[:2][gm.cell_host[:2] > 0.0]
        p.contact_depth = CONTACT_DEPTH_CELLS * float(cells.min()) if cfg.collisions and cells.size else 0.0
        self.unrolled, can_tile, always_tiled = designs(gm.nx, gm.ny, cfg, gm.device.is_cuda, gs.carried,
                                                        topo.families)
        if contacts:  # the contacts' stage: the generic design's, or the tiled one's cut at its sweeps
            self.unrolled = False
            can_tile = can_tile and not self.flags.xpbd and TILED_CONTACTS
        self.tiled = can_tile and (always_tiled or gm.count <= AUTO_TILED_MAX_FLIERS)
        cap, d = gm.capacity, gm.device
        # the bending's scratch in memory: the generic design's (the unrolled one keeps it in
        # registers, the tiled one in shared memory)
        scratch = self.flags.primal and not (self.tiled or self.unrolled)
        p.delta = wp.zeros((gm.n, cap) if self.flags.jacobi or scratch else (1, 1), dtype=vec3, device=d)
        p.target = wp.zeros((gm.n, cap) if scratch else (1, 1), dtype=vec3, device=d)
        p.diag = wp.zeros((gm.n, cap) if scratch else (1, 1), dtype=sc, device=d)
        p.bend_lin, p.bend_inc, p.bend_coef = step_tiled.bending_tables(topo, d)
        p.lam = wp.zeros((max(topo.constraint_count, 1), cap) if self.flags.xpbd else (1, 1), dtype=sc, device=d)
        p.contact_rows = wp.full((1, 1), -1, dtype=int, device=d)  # the tiled contact sweep's (below)
        p.turn = wp.zeros(cap if self.flags.contacts else 1, dtype=wp.vec2i, device=d)
        p.turn_last = wp.zeros(cap if self.flags.contacts else 1, dtype=sc, device=d)
        self.params = p
        self.m = gm.struct(model.bounds)
        self.s = gs.struct(state.clock, sc)
        self.c = control.struct(key, sc)
        if self.tiled:
            self.slots = step_tiled.slot_tables(topo, self.tiled_lanes(), gm.device)
            tiled_args = (step_tiled.padded(gm.n), self.flags, self.families,
                          step_tiled.lam_capacity(topo) if self.flags.xpbd else 0, topo.rest_row_count,
                          step_tiled.family_rows(topo), step_tiled.linear_rows(topo))
            if self.flags.contacts:  # a frame with paper-paper contacts: its sweeps one by one
                self.split_kernels = step_tiled.tiled_step_kernel(*tiled_args, split=True)
                p.contact_rows = step_tiled.contact_table(topo, self.tiled_lanes(), d)
            else:
                self.kernel = step_tiled.tiled_step_kernel(*tiled_args)
        elif self.unrolled:
            self.kernel = step_unrolled.unrolled_step_kernel(topo, self.flags)
        else:
            self.kernel = step_kernel(self.flags, self.families)
            if self.flags.contacts:  # a frame with paper-paper contacts: its sweeps one by one
                self.split_kernels = sweep_kernels(self.flags, self.families)
        self.design = "tiled" if self.tiled else "unrolled" if self.unrolled else "generic"
        if gs.creasing:
            self.crease_kernel = crease.crease_kernel(sc, creasing_families(topo))
            self.crease_yield = sc(2.0 * math.sin(0.5 * cfg.crease_angle))

    def tiled_lanes(self) -> int:
        return self.model.topology.lanes

    def launch(self, solver) -> None:
        self.hold()
        self.run()
        self.after(solver)

    def hold(self) -> None:
        """The fingers' holds (before the step)."""
        grab_kernels.launch_hold(self.control, self.state, self.model.substeps if self.glide else 0)

    def record_split(self) -> None:
        """Record the launches of a frame cut at its sweeps (step.sweep_kernels) for
        :meth:`launch_split` to replay (a wp.Launch skips the packing of the arguments, most of a
        small launch's cost): once a frame, as the arguments' arrays may change between frames."""
        gm = self.model
        args = [self.m, self.s, self.c, self.params]
        if self.tiled:
            kernels = dict(zip(("substep", "sweep", "end"), self.split_kernels))
            self._split = {kind: self._launch_tiled(kernel, record=True) for kind, kernel in kernels.items()}
            self._split["start"] = self._launch_wind(record=True) if self.flags.has_wind else None
        else:
            kernels = dict(zip(("start", "substep", "sweep", "end"), self.split_kernels))
            self._split = {kind: wp.launch(kernel, dim=gm.capacity, device=gm.device,
                                           inputs=args + ([0] if kind == "sweep" else []), record_cmd=True)
                           for kind, kernel in kernels.items()}

    def launch_split(self, kind: str, it: int = 0) -> None:
        """One launch of the frame cut at its sweeps, as :meth:`record_split` recorded it this
        frame: ``kind`` "start", "substep", "sweep" (sweep ``it`` of the substep) or "end"."""
        cmd = self._split[kind]
        if cmd is None:  # the tiled design's start without wind
            return
        if kind == "sweep":
            cmd.set_param_by_name("it", it)
        cmd.launch()

    def swept(self, it: int) -> bool:
        """Whether, after sweep ``it`` of a frame cut at its sweeps, no flier of the group that
        steps sweeps again in this substep (step.sweep_kernels: its turn flag, set where the
        tolerance is met; or ``it`` is its last sweep)."""
        if it + 1 >= self.params.sweeps_max:
            return True
        if not self.flags.converge:
            return False
        active = self.state.active.numpy()
        stepping = (active == sleep_kernels.AWAKE) | (active == sleep_kernels.HELD)
        return bool((self.params.turn.numpy()[:, 0][stepping] != 0).all())

    def _launch_wind(self, record: bool = False):
        """The frame's air impulse, a thread per particle (the tiled design's frame start)."""
        gm = self.model
        return wp.launch(wind_particles_kernel(gm.scalar), dim=(gm.n, gm.capacity), device=gm.device,
                         inputs=[self.m, self.s, self.c, self.params], record_cmd=record)

    def _launch_tiled(self, kernel, record: bool = False):
        """A tiled kernel over the group's slots, a block each (sweep index 0: launch_split sets it)."""
        gm = self.model
        return wp.launch_tiled(kernel, dim=[gm.capacity], block_dim=self.tiled_lanes(), device=gm.device,
                               inputs=[*self.slots, self.m, self.s, self.c, self.params, 0], record_cmd=record)

    def run(self) -> None:
        """The step kernel."""
        gm = self.model
        args = [self.m, self.s, self.c, self.params]
        if self.tiled:
            if self.flags.has_wind:  # the tiled kernel has no wind stage: the impulse goes first
                self._launch_wind()
            self._launch_tiled(self.kernel)
        elif self.unrolled:
            wp.launch(self.kernel, dim=gm.capacity, block_dim=step_unrolled.BLOCK_DIM, device=gm.device, inputs=args)
        else:
            wp.launch(self.kernel, dim=gm.capacity, device=gm.device, inputs=args)

    def after(self, solver) -> None:
        """What follows the step: the fingers' landing, the creases, the shape checks."""
        gm = self.model
        if self.glide:
            grab_kernels.launch_land(self.control, self.state)
        if self.flags.creases:
            wp.launch(self.crease_kernel, dim=gm.capacity, device=gm.device,
                      inputs=[self.m, self.s, self.params, gm.hinge, self.state.creases, self.crease_yield])
        shape_checks.launch_shape_checks(self.m, self.s, gm, solver.config, solver.restoring(),
                                         self.flags.sleeping)


class Solver:
    """Steps a board's :class:`~warpboard.model.Model` on its :class:`~warpboard.state.State` under
    its :class:`~warpboard.control.Control`, with the settings ``config`` (a SimConfig).

    ``use_graph``: replay frames as a captured graph (the default on CUDA; on the CPU Warp records
    the launches and replays them the same way). ``capture_count``: frames captured so far.
    """

    def __init__(self, config, device):
        self._config = config
        self._settings = 0  # bumped when the settings change (a new plan and capture)
        self.device = wp.get_device(device)
        self.use_graph = self.device.is_cuda
        self.capture_count = 0
        self._graph = None
        self._signature = None
        self._plans: dict = {}

    @property
    def config(self):
        """The settings (a SimConfig; its ``wind`` is not read: the control holds the air)."""
        return self._config

    @config.setter
    def config(self, value) -> None:
        self._config = value
        self._settings += 1

    def sleeping(self, control) -> bool:
        """Whether fliers may fall asleep: sleeping on, and no air that moves (it moves every flier)."""
        air = control.air
        return self.config.sleep_speed > 0.0 and not (air is not None and not air.still)

    def restoring(self) -> bool:
        return self._restoring

    def plan(self, model, state, control) -> dict:
        """The groups' launch plans, made again when the model, the control or the settings changed."""
        signature = (model.version, control.version, self._settings)
        if signature != self._signature:
            air = control.air
            self._restoring = self.config.restore_strain > 0.0 and not (air is not None and not air.still)
            self._plans = {key: _GroupPlan(self, key, model, state, control)
                           for key, gm in model.groups.items() if gm.count}
            self._contact_plans = {}  # made when a group first has contacts (SimConfig.collisions)
            self._layout = (model, state, control)
            self._signature = signature
            self._graph = None
        return self._plans

    def _contact_plan(self, key) -> _GroupPlan:
        """The group ``key``'s plan for frames with paper-paper contacts (the frame cut at its
        sweeps, with the contacts' stage), made on first use."""
        if key not in self._contact_plans:
            self._contact_plans[key] = _GroupPlan(self, key, *self._layout, contacts=True)
        return self._contact_plans[key]

    def _launch_in_contact(self, keys, plans, contacts) -> None:
        """The frame of the groups ``plans`` whose fliers may touch other paper, cut at its
        sweeps (step.sweep_kernels) so that each sweep reads the others' particles as the sweep
        before left them (``contacts.snapshot``): Jacobi between fliers, Gauss-Seidel within one.
        The frame's substeps run in rounds, as many as the most substeps of a group; a group of
        fewer substeps runs one in as many rounds as it has substeps. Only the fliers of the
        candidates sweep so (the group's others ran its own design, :meth:`_launch`, and are set
        aside until the frame's end)."""
        for plan in plans:  # the holds are done (_launch)
            plan.record_split()
            plan.launch_split("start")
        rounds = max(plan.model.substeps for plan in plans)
        for r in range(rounds):
            part = [p for p in plans if ((r + 1) * p.model.substeps) // rounds > (r * p.model.substeps) // rounds]
            contacts.substep_start(r)
            contacts.snapshot(start=True)
            for plan in part:
                plan.launch_split("substep")
            least = max(plan.params.iterations for plan in part)
            for it in range(max(plan.params.sweeps_max for plan in part)):
                contacts.snapshot()
                for plan in part:
                    if it < plan.params.sweeps_max:
                        plan.launch_split("sweep", it)
                # on the CPU, where reading the flags back costs nothing: once every flier has met
                # the tolerance, the later sweeps would return at once and their copies go unread
                if self.device.is_cpu and it + 1 >= least and all(plan.swept(it) for plan in part):
                    break
            contacts.substep_end(r == rounds - 1)
        for key, plan in zip(keys, plans):
            plan.launch_split("end")
            contacts.unpark(key)
            plan.after(self)

    def design_of(self, key) -> str:
        """The design the group ``key`` runs in a frame without paper-paper contacts: "generic",
        "unrolled" or "tiled" (with contacts, SimConfig.collisions, the tiled one where this is
        tiled and TILED_CONTACTS, else the generic one)."""
        return self._plans[key].design

    def step(self, model, state, control, dt: float | None = None) -> None:
        """One frame of ``dt`` seconds (the settings' dt: another dt is refused)."""
        if dt is not None and dt != self.config.dt:
            raise ValueError(f"dt must be the settings' dt={self.config.dt!r} s (substeps and damping are "
                             f"compiled for it), got {dt!r}")
        plans = self.plan(model, state, control)
        near = control.contacts.near_groups if control.contacts is not None else ()
        if near:  # paper-paper contacts this frame: the groups in contact sweep in step
            self._launch(plans, state, near, control.contacts)
            return
        if not self.use_graph:
            self._launch(plans, state)
            return
        if self._graph is None:
            self._launch(plans, state)  # uncaptured: loads the modules and advances this frame
            with wp.ScopedCapture(self.device) as capture:
                self._launch(plans, state)
            self._graph = capture.graph
            self.capture_count += 1
            return
        wp.capture_launch(self._graph)

    def _launch(self, plans, state, near=(), contacts=None) -> None:
        for key, plan in plans.items():
            if key not in near:
                plan.launch(self)
            else:  # a group in contact: its fliers that touch nothing this frame run its own design
                plan.hold()  # every flier's, before any of them steps
                contacts.park(key, sweeping=True)
                plan.run()
                contacts.unpark(key)
                contacts.park(key, sweeping=False)
        if near:
            keys = [key for key in near if key in plans]
            self._launch_in_contact(keys, [self._contact_plan(key) for key in keys], contacts)
        wp.launch(advance_clock, dim=1, inputs=[state.clock, state.clock.dtype(self.config.dt)], device=self.device)
