"""Simulation settings: :class:`SimConfig` and :class:`Wind` (plain, validated dataclasses)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

import numpy as np

SQRT_MODES = ("approx", "exact")
SOLVERS = ("gauss-seidel", "colored", "jacobi", "seed")
MODELS = ("paper", "chords")
#: (substeps, iterations) when left out: the paper model's, and the seed's 1 x 15
DEFAULT_SWEEPS = {"paper": (7, 2), "chords": (3, 4), "seed": (1, 15)}
#: SimConfig.tolerance by model: the paper model sweeps on (up to 4 x 2 sweeps a substep) while a
#: sweep still corrects a stretch pair by 0.5 % of its length. On the CPU (2026-12-21, commit
#: 61eb266) that takes the breeze's worst stretch from 7.08 % to 1.41 % for 1.2x the time of 256
#: A4 fliers in wind (benchmarks/RESULTS.md, section 0)
DEFAULT_TOLERANCE = {"paper": 0.005, "chords": 0.0, "seed": 0.0}
#: past TIGHT_SWEEPS x ``iterations`` sweeps a substep, a converging solve sweeps on (up to
#: ``max_iterations``) only while a sweep corrects a pair by more than LOOSE_TOLERANCE times the
#: tolerance, and only where no finger holds the flier: paper that strikes the board edge-on is
#: stopped particle by particle, and the sweeps carry the stop along the sheet a few rows at a
#: time. The demo's breeze peaked at 2.3-4.1 % at four gust seeds with 8 sweeps at most, at
#: 0.7-0.9 % with up to 64 past 8 at twice the tolerance (CPU, 2026-12-21). Held paper stops at
#: TIGHT_SWEEPS: a finger's pull can be more than the paper reaches, and swept on, a corner
#: folded by a finger creased into a shape that never fell asleep. So do the sweeps in paper
#: contact (SimConfig.collisions), each a launch, where more sweeps pressed harder against the
#: contacts (a gust over overlapping fliers: 14.4 % at 64, 8.7 % at 8).
TIGHT_SWEEPS = 4
LOOSE_TOLERANCE = 2.0
#: the most sweeps a substep of a converging solve, times ``iterations`` (SimConfig.max_iterations)
MAX_SWEEPS = 32
#: bending stiffness of 80 g/m^2 office paper, N m: D = E t^3 / (12 (1 - nu^2)) with E = 2.92 GPa,
#: t = 110 um, nu = 0.3 (printing paper, Sci. Rep. 4, 6275 (2014), table 2): 3.6e-4 N m
PAPER_BENDING_STIFFNESS = 2.92e9 * 110e-6 ** 3 / (12.0 * (1.0 - 0.3 ** 2))
#: the paper model's default crease angle, rad (SimConfig.crease_angle)
CREASE_ANGLE = math.radians(40.0)
PRECISIONS = ("float32", "float64")
KERNELS = ("auto", "generic", "unrolled", "tiled")
MAX_SUBSTEP_FACTOR = 16  #: the most a slender or fine flier's substeps are multiplied by (SimConfig.substeps_for)


def check_real(name: str, value, *, low=None, high=None, low_open=False, integer=False):
    """Return ``value`` as a float (or int) or raise a TypeError/ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a {'integer' if integer else 'number'}, got {value!r}")
    if integer:
        if int(value) != value:
            raise ValueError(f"{name} must be an integer, got {value!r}")
        value = int(value)
    else:
        value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if low is not None and (value <= low if low_open else value < low):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}, got {value!r}")
    return value


def check_vector(name: str, value, n: int, **limits) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``n`` finite floats or raise naming it."""
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a sequence of {n} numbers, got {value!r}")
    try:
        items = tuple(value)
    except TypeError:
        raise TypeError(f"{name} must be a sequence of {n} numbers, got {value!r}") from None
    if len(items) != n:
        raise ValueError(f"{name} must have {n} components, got {value!r}")
    return tuple(check_real(f"{name}[{k}]", v, **limits) for k, v in enumerate(items))


@dataclass(frozen=True)
class Wind:
    """A steady wind with seeded, deterministic gusts.

    The air velocity at board point ``x`` and time ``t`` is
    ``velocity + |velocity| * gust * g(x, t)``, where each component of ``g`` is a sum of four
    travelling sine waves of wavelength about ``gust_length`` and period about ``gust_period``
    with phases drawn from ``seed``. The force on each vertex is the drag of the air's
    velocity relative to the vertex along the normal of its triangles, on a third of their area:
    ``F = 0.5 * air_density * drag * area / 3 * (v_rel . n) |v_rel . n| n``.
    """

    velocity: tuple[float, float, float] = (1.0, 0.0, 0.0)  #: steady air velocity, m/s (0: still air, see ``still``)
    gust: float = 0.5  #: gust amplitude relative to ``|velocity|`` (0 = steady)
    gust_length: float = 0.6  #: gust wavelength, m
    gust_period: float = 1.5  #: gust period, s
    seed: int = 0  #: seed of the gust phases
    air_density: float = 1.2  #: kg/m^3
    drag: float = 1.0  #: drag coefficient of a sheet along its normal

    def __post_init__(self):
        object.__setattr__(self, "velocity", check_vector("wind.velocity", self.velocity, 3))
        object.__setattr__(self, "gust", check_real("wind.gust", self.gust, low=0.0, high=10.0))
        object.__setattr__(
            self, "gust_length", check_real("wind.gust_length", self.gust_length, low=0.0, low_open=True)
        )
        object.__setattr__(
            self, "gust_period", check_real("wind.gust_period", self.gust_period, low=0.0, low_open=True)
        )
        object.__setattr__(self, "seed", check_real("wind.seed", self.seed, low=0, integer=True))
        object.__setattr__(self, "air_density", check_real("wind.air_density", self.air_density, low=0.0))
        object.__setattr__(self, "drag", check_real("wind.drag", self.drag, low=0.0))

    @property
    def still(self) -> bool:
        """Whether this is still air: zero velocity, and so no gusts (they scale with it). Still air
        drags paper that moves through it (an A4 sheet flung face-on at 5 m/s is down to 0.27 m/s
        half a second later) but moves none at rest, so fliers in it still fall asleep, the shape
        restore still runs, and setting it wakes nothing. ``SimConfig(wind=None)`` is no air at
        all, and no drag work."""
        return self.velocity == (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SimConfig:
    """Solver and scene settings of a :class:`~warpboard.Board`. Units: metres, seconds, kg.

    Every field is checked on construction; a bad value raises a ValueError or TypeError that
    names it.
    """

    dt: float = 1.0 / 60.0  #: time of one frame, s
    #: the flier's constraints: "paper" (inextensible stretch solved along each substep's start
    #: directions, shear that resists only stretch, and curvature and twist bending of
    #: ``bending_stiffness``, solved in primal form once a substep; warpboard/families.py) or "chords" (the seed's Provot distance constraints, structural,
    #: shear and two-cell bending chords, with ``sqrt``, ``compliance`` and ``bending_compliance``).
    #: ``solver="seed"`` is the chords at the seed's 1 x 15 sweeps and approximate square root.
    model: str = "paper"
    #: Verlet steps per frame of a flier of up to 6 cells a side that is not slender (others take
    #: more: ``slender_aspect``, ``fine_cells``). Left out (None): 7 for the paper model (with 2
    #: sweeps), 3 for the chords (with 4), 1 for the seed (with 15): DEFAULT_SWEEPS.
    substeps: int | None = None
    iterations: int | None = None  #: constraint-relaxation sweeps per substep (None: see ``substeps``)
    #: the stretch solve's tolerance: a flier's substep runs at least ``iterations`` sweeps, then
    #: sweeps on until a sweep's largest stretch correction is under ``tolerance`` times its
    #: constraint's rest length (over-relaxed: 1.5 times the stretch it finds), and past
    #: TIGHT_SWEEPS x ``iterations`` sweeps while it is over LOOSE_TOLERANCE times that, up to
    #: ``max_iterations``. 0: every substep runs ``iterations`` sweeps. None: DEFAULT_TOLERANCE
    #: (0.005 for the paper model, 0 for the chords and the seed)
    tolerance: float | None = None
    #: the most sweeps a substep with a ``tolerance`` (None: MAX_SWEEPS x ``iterations``)
    max_iterations: int | None = None
    #: the paper's bending stiffness D, N m (the paper model): 80 g/m^2 office paper's, 3.6e-4
    #: (PAPER_BENDING_STIFFNESS); 0 bends freely
    bending_stiffness: float = PAPER_BENDING_STIFFNESS
    #: the paper model's creases, rad: a hinge of the bending stencils (three particles along a
    #: row or a column, or a cell's twist) bent this much past its rest angle takes a permanent
    #: set, its rest angle following the bend (ideal plasticity), so that a folded corner stays
    #: folded when let go (kernels/crease.py). A flier is checked while a finger holds it and
    #: while it has a crease; others pay one read a frame. 0: paper never creases.
    crease_angle: float = CREASE_ANGLE
    #: a flier longer than this many times its width takes ``substeps x ceil(aspect / slender_aspect)``
    #: substeps (at most MAX_SUBSTEP_FACTOR times, and 1000): the sweeps leave a strip's bending in
    #: its own plane an error that grows as (aspect / substeps)^2 (a 40 cm x 1.2 cm strip clamped
    #: at one end droops 31 cm at 3 substeps, 0.9 cm at 24; benchmarks/clamped_strip.py). Only
    #: slender fliers pay for it: each substep count is a launch of its own. 0: off.
    slender_aspect: float = 4.0
    #: a flier with more than this many cells along a side takes ``substeps x ceil(cells /
    #: fine_cells)`` substeps (at most MAX_SUBSTEP_FACTOR times with ``slender_aspect``, whichever
    #: asks more): the sweeps carry a correction along a row of n cells in about n^2 of them, so a
    #: fine grid stretches more at the same substeps (an 18x18 flier on four pins in a breeze:
    #: 125 % at most at 3 substeps, 48 % at 6). 0: off.
    fine_cells: int = 6
    #: the most gravity may move a flier in a substep, as a share of its shortest cell, per sweep:
    #: one whose cells are shorter takes ``substeps x ceil(sqrt(|g| h^2 / (fall_share *
    #: iterations * cell)))`` substeps (at most MAX_SUBSTEP_FACTOR times with ``slender_aspect``
    #: and ``fine_cells``, whichever asks most). Each substep gravity moves the free particles
    #: |g| h^2 against what holds the flier, and the sweeps take that move back along its cells:
    #: what they leave is the stretch a flier keeps at rest, about 200 x |g| h^2 / (cell x
    #: iterations) (benchmarks/RESULTS.md, section 4; benchmarks/resting_stretch.py). Small
    #: fliers keep the most: at the chords' 3 x 4 a 2 cm flier of 7 x 7 rested on the ledge at
    #: 6.3 % RMS, 26 % at one constraint, over the shape restore's limit, and was put back into
    #: its shape after it landed; with the rule it takes 6 substeps and rests at 1.6 % (1.0 % on
    #: a pin). An A4 flier at the chords' 3 x 4 (0.2 % of a cell a sweep) or the seed's 1 x 15
    #: (0.5 %) takes none more; at 3 x 4, fliers of 7 x 7 under 7.5 cm do. A resting flier
    #: sleeps, so the substeps cost only while it moves. 0: off.
    fall_share: float = 0.006
    sqrt: str = "approx"  #: the chords' projection: "approx" (Jakobsen 2001's first-order one) or "exact"
    #: "gauss-seidel" (grid order), "colored" (by colour groups), "jacobi", or "seed": the seed's
    #: scheme as a named variant to measure against (model="chords" in grid order, with the
    #: approximate square root and, unless given, 1 substep x 15 sweeps)
    solver: str = "gauss-seidel"
    relaxation: float = 1.0  #: Jacobi over-relaxation factor omega (1 = plain averaging)
    #: the chords' XPBD compliance of structural and shear constraints, m/N (0: rigid; at most 1000)
    compliance: float = 0.0
    bending_compliance: float = 0.0  #: the chords' XPBD compliance of bending chords, m/N (at most 1000)
    #: long-range attachments to pins and grabs (Kim et al. 2012): after each sweep every particle
    #: is kept within its rest distance of each held one (None: on for the paper model, which
    #: gives them slack where the anchors themselves are beyond the paper's reach; off for the
    #: chords)
    long_range: bool | None = None
    #: "float32", or "float64" for reference runs. In float32, groups whose substep moves paper
    #: by under 64 float32 spacings under gravity (substeps shorter than 1.25 ms on a 2 m board)
    #: carry each move's rounding to the next (kernels/integrate.py), so that short substeps
    #: keep gravity and damping far from the board's origin
    precision: str = "float32"
    #: "auto": on CUDA the fastest kernel that applies: for the paper model the tiled one (in
    #: either order, at every count); for the chords with solver="colored", the tiled one for
    #: boards of up to 4,500 fliers of a grid shape (any number for grids over 64 particles),
    #: else the register-resident one generated per grid shape (grids of up to 64 particles,
    #: float32 Gauss-Seidel), else the generic one; on the CPU the generic kernel. "unrolled"
    #: asks for the generated kernel on any device wherever it applies; "generic" never; "tiled":
    #: one thread block per flier, its particles in shared memory (not with solver="jacobi"). See
    #: warpboard/solver.py.
    kernel: str = "auto"
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)  #: m/s^2
    damping: float = 0.5  #: velocity decay rate, 1/s (velocity scales by exp(-damping * t))
    push: float = 0.5  #: acceleration pressing every particle toward the board (-z), m/s^2
    friction: float = 0.4  #: Coulomb friction coefficient of paper on the ledge and the frame's sides
    #: paper areal density, kg/m^2 (80 g/m^2 office paper), within [1e-6, 1000] so that a
    #: particle's inverse mass is finite and the projection's divisor normal in float32
    grammage: float = 0.080
    thickness: float = 1e-4  #: paper thickness, m: stacked fliers rest this far apart in z
    paper_friction: float = 0.4  #: Coulomb friction coefficient of paper on paper (with collisions)
    lift: float = 0.02  #: height a grabbed particle is lifted above its rest height, m
    grab_radius: float = 0.02  #: particles within this distance of a touch are grabbed, m
    depth: float = 0.25  #: particles are kept within z in [0, depth] (the glass), m
    max_speed: float = 30.0  #: particles move at most this fast, m/s (a guard against violent input)
    #: a flier whose particles all move slower than this for ``sleep_time`` falls asleep and costs
    #: nothing until it is touched, pinned, unpinned, blown or woken, m/s (0: never sleep)
    sleep_speed: float = 0.005
    sleep_time: float = 0.5  #: s, see ``sleep_speed``
    #: RMS stretch (structural and shear constraints), or three times it at one constraint
    #: (restore.RESTORE_PEAK: a few cells tangled in a long flier), or a fifth of it while at the
    #: speed cap (restore.RESTORE_CAPPED: a turn its constraints feed), above which an awake flier
    #: that no finger holds is put back into its flat shape, over a quarter second: paper dragged
    #: through itself into a tangle, or crushed, that the constraints alone cannot undo
    #: (kernels/restore.py).
    #: Checked every 0.1 s, restored after three checks in a row over it; 0 turns it off, and so
    #: does wind (gusts load paper on pins past it at coarse settings: stretch cannot tell that
    #: from a tangle), until it drops. The default is the stability map's line of paper-like
    #: (benchmarks/RESULTS.md, section 4); resting paper keeps under 1 %. Raise it for soft paper
    #: (XPBD compliance). Still air (``Wind.still``) leaves it on.
    restore_strain: float = 0.05
    #: None: no air at all, and no wind work in the kernels; ``Wind(velocity=(0, 0, 0))``: still
    #: air, whose drag slows paper moving through it (``Wind.still``)
    wind: Wind | None = None
    #: paper-paper collisions (within a flier and between fliers): contacts with friction
    #: (``paper_friction``) in the sweeps, and a proximity push and a continuous check with
    #: impact zones after the step (warpboard/collisions.py); the step kernel is then the generic
    #: one
    collisions: bool = False

    def __post_init__(self):
        object.__setattr__(self, "dt", check_real("dt", self.dt, low=0.0, low_open=True, high=1.0))
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {self.model!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.solver == "seed":
            object.__setattr__(self, "model", "chords")
            if self.sqrt != "approx":
                raise ValueError(f"solver='seed' uses the approximate square root, got sqrt={self.sqrt!r}")
        sweeps = DEFAULT_SWEEPS["seed" if self.solver == "seed" else self.model]
        if self.substeps is None:
            object.__setattr__(self, "substeps", sweeps[0])
        if self.iterations is None:
            object.__setattr__(self, "iterations", sweeps[1])
        object.__setattr__(self, "substeps", check_real("substeps", self.substeps, low=1, high=1000, integer=True))
        object.__setattr__(
            self, "iterations", check_real("iterations", self.iterations, low=1, high=10000, integer=True)
        )
        if self.tolerance is None:
            object.__setattr__(self, "tolerance", DEFAULT_TOLERANCE["seed" if self.solver == "seed" else self.model])
        object.__setattr__(self, "tolerance", check_real("tolerance", self.tolerance, low=0.0, high=1.0))
        if self.max_iterations is not None:
            object.__setattr__(self, "max_iterations", check_real("max_iterations", self.max_iterations,
                                                                  low=self.iterations, high=10000, integer=True))
        if self.sqrt not in SQRT_MODES:
            raise ValueError(f"sqrt must be one of {SQRT_MODES}, got {self.sqrt!r}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {self.precision!r}")
        if self.kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {self.kernel!r}")
        if self.kernel == "tiled" and self.solver == "jacobi":
            raise ValueError("kernel='tiled' projects Gauss-Seidel rows in parallel and needs solver='gauss-seidel' "
                             "or 'colored', got solver='jacobi'")
        object.__setattr__(self, "relaxation", check_real("relaxation", self.relaxation, low=0.0, low_open=True, high=2.0))
        # over 1000 m/N a constraint holds nothing at any substep (paper of springs of 1 mN/m)
        object.__setattr__(self, "compliance", check_real("compliance", self.compliance, low=0.0, high=1e3))
        object.__setattr__(self, "bending_compliance",
                           check_real("bending_compliance", self.bending_compliance, low=0.0, high=1e3))
        object.__setattr__(self, "slender_aspect", check_real("slender_aspect", self.slender_aspect, low=0.0))
        object.__setattr__(self, "fine_cells", check_real("fine_cells", self.fine_cells, low=0, high=10000, integer=True))
        object.__setattr__(self, "fall_share", check_real("fall_share", self.fall_share, low=0.0))
        if 0.0 < self.slender_aspect < 1.0:
            raise ValueError(f"slender_aspect must be 0 (off) or at least 1, got {self.slender_aspect!r}")
        most = min(1000, self.substeps * MAX_SUBSTEP_FACTOR)  # the most substeps any flier takes
        for name in ("compliance", "bending_compliance"):  # the kernels take compliance / h^2 in float32
            if getattr(self, name) / (self.dt / most) ** 2 > 1e30:
                raise ValueError(f"{name}={getattr(self, name)!r} over the substep's h^2 (dt={self.dt!r}, "
                                 f"{most} substeps) overflows float32")
        object.__setattr__(self, "bending_stiffness",
                           check_real("bending_stiffness", self.bending_stiffness, low=0.0, high=1e3))
        object.__setattr__(self, "crease_angle", check_real("crease_angle", self.crease_angle, low=0.0, high=math.pi))
        if self.model == "paper":
            for name in ("compliance", "bending_compliance"):
                if getattr(self, name):
                    raise ValueError(f"{name} is a setting of the chords model (model='chords'); the paper model "
                                     f"is inextensible and bends with bending_stiffness, got "
                                     f"{name}={getattr(self, name)!r}")
            if self.sqrt != "approx":
                raise ValueError(f"sqrt is a setting of the chords model (model='chords'); the paper model solves "
                                 f"exactly, got sqrt={self.sqrt!r}")
        if self.long_range is None:
            object.__setattr__(self, "long_range", self.model == "paper")
        if not isinstance(self.long_range, bool):
            raise TypeError(f"long_range must be a bool, got {self.long_range!r}")
        if self.solver == "jacobi" and (self.compliance or self.bending_compliance):
            raise ValueError("XPBD compliance needs a Gauss-Seidel solver, got solver='jacobi'")
        object.__setattr__(self, "gravity", check_vector("gravity", self.gravity, 3))
        object.__setattr__(self, "damping", check_real("damping", self.damping, low=0.0))
        object.__setattr__(self, "push", check_real("push", self.push, low=0.0))
        object.__setattr__(self, "friction", check_real("friction", self.friction, low=0.0))
        object.__setattr__(self, "sleep_speed", check_real("sleep_speed", self.sleep_speed, low=0.0))
        object.__setattr__(self, "sleep_time", check_real("sleep_time", self.sleep_time, low=0.0, high=1e6))
        object.__setattr__(self, "restore_strain", check_real("restore_strain", self.restore_strain, low=0.0))
        object.__setattr__(self, "grammage", check_real("grammage", self.grammage, low=1e-6, high=1e3))
        object.__setattr__(self, "thickness", check_real("thickness", self.thickness, low=0.0))
        object.__setattr__(self, "paper_friction", check_real("paper_friction", self.paper_friction, low=0.0))
        object.__setattr__(self, "lift", check_real("lift", self.lift, low=0.0))
        object.__setattr__(self, "grab_radius", check_real("grab_radius", self.grab_radius, low=0.0))
        object.__setattr__(self, "depth", check_real("depth", self.depth, low=0.0, low_open=True))
        object.__setattr__(self, "max_speed", check_real("max_speed", self.max_speed, low=0.0, low_open=True))
        if not isinstance(self.collisions, bool):
            raise TypeError(f"collisions must be a bool, got {self.collisions!r}")
        if self.wind is not None and not isinstance(self.wind, Wind):
            raise TypeError(f"wind must be a Wind or None, got {self.wind!r}")
        if self.lift >= self.depth:
            raise ValueError(f"lift must be smaller than depth={self.depth}, got {self.lift!r}")

    @property
    def order(self) -> str:
        """The Gauss-Seidel order of the sweeps: "grid", "colored" or "jacobi" (no order)."""
        return {"colored": "colored", "jacobi": "jacobi"}.get(self.solver, "grid")

    @property
    def xpbd(self) -> bool:
        """Whether the XPBD multipliers are used (any compliance > 0)."""
        return self.compliance > 0.0 or self.bending_compliance > 0.0

    @property
    def moving_air(self) -> bool:
        """Whether the air moves (a wind that is not still): it moves every flier, so nothing
        sleeps and the shape restore waits (see ``restore_strain``)."""
        return self.wind is not None and not self.wind.still

    @property
    def sweep_limit(self) -> int:
        """The most sweeps a substep with a ``tolerance``: ``max_iterations``, or MAX_SWEEPS x
        ``iterations``."""
        return MAX_SWEEPS * self.iterations if self.max_iterations is None else self.max_iterations

    @property
    def sweep_tight(self) -> int:
        """The sweeps a substep with a ``tolerance`` runs on to while a correction is over it:
        TIGHT_SWEEPS x ``iterations`` (no more than ``sweep_limit``); past them only while one is
        over LOOSE_TOLERANCE times it."""
        return min(TIGHT_SWEEPS * self.iterations, self.sweep_limit)

    @property
    def substep_dt(self) -> float:
        """Time of one substep of a flier that takes the board's ``substeps``, s; a slender or fine
        flier takes more (:meth:`substeps_for`), and the package reads each group's own."""
        return self.dt / self.substeps

    def substeps_for(self, width: float, height: float, cells: int = 1, cell: float = math.inf) -> int:
        """Substeps per frame of a flier of ``width`` x ``height`` (m) with at most ``cells`` cells
        along a side and ``cell`` (m) its shortest cell side: ``substeps``, times ``ceil(aspect /
        slender_aspect)`` for a slender one, ``ceil(cells / fine_cells)`` for a fine one and
        ``ceil(sqrt(|g| h^2 / (fall_share * iterations * cell)))`` for one of short cells, whichever is most
        (see each)."""
        return int(self.substep_counts(np.array([[width, height]], dtype=np.float64), np.array([cells]),
                                       np.array([cell], dtype=np.float64))[0])

    def substep_counts(self, sizes: np.ndarray, cells: np.ndarray, cell: np.ndarray | None = None) -> np.ndarray:
        """:meth:`substeps_for` of fliers of ``sizes`` (k, 2) m, ``cells`` (k,) and shortest cell
        sides ``cell`` (k,) m (None: no flier's cells ask for more), as an array."""
        long, short = sizes.max(axis=1), sizes.min(axis=1)
        factor = np.ones(len(sizes), dtype=np.int64)
        if self.slender_aspect > 0.0:  # sizes are positive (Board.add_fliers checks them)
            ratio = long / (self.slender_aspect * short)
            slender = ratio > 1.0
            factor[slender] = np.ceil(np.minimum(ratio[slender], MAX_SUBSTEP_FACTOR) - 1e-9).astype(np.int64)
        if self.fine_cells > 0:
            factor = np.maximum(factor, -(-np.asarray(cells, dtype=np.int64) // self.fine_cells))
        if self.fall_share > 0.0 and cell is not None:  # gravity's move a substep, in shares of a cell a sweep
            fall = math.hypot(*self.gravity) * (self.dt / self.substeps) ** 2 / (
                self.fall_share * self.iterations * np.asarray(cell))
            needed = np.ceil(np.sqrt(np.minimum(fall, float(MAX_SUBSTEP_FACTOR) ** 2)) - 1e-9).astype(np.int64)
            factor = np.maximum(factor, needed)
        return np.minimum(1000, self.substeps * np.minimum(MAX_SUBSTEP_FACTOR, factor))

    @property
    def restore_schedule(self) -> tuple[int, int, float]:
        """Frames between two stretch checks, frames of a restore, and the share of the way to
        its shape a restored flier moves each frame (kernels/restore.py)."""
        from .kernels import restore

        check = max(1, math.ceil(restore.RESTORE_CHECK / self.dt - 1e-9))
        frames = max(1, math.ceil(restore.RESTORE_TIME / self.dt - 1e-9))
        return check, frames, -math.expm1(-restore.RESTORE_RATE * self.dt)

    @property
    def sleep_frames(self) -> int:
        """Frames in a row a flier must stay still before it falls asleep."""
        return max(1, math.ceil(self.sleep_time / self.dt - 1e-9))
