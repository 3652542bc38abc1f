# The frame of a group of fliers, written once. Every design of the step (step.py: a thread per
# flier in memory; step_unrolled.py: a thread per flier in registers; step_tiled.py: a block per
# flier in shared memory) runs these stages in this order and nests them the same way:
#
#   frame:        FRAME_START, then `substeps` x (SUBSTEP, then `iterations` x SWEEP), then FRAME_END
#
# With StepFlags.converge a substep sweeps on past `iterations`, up to `sweeps_tight`, while its
# last sweep's largest stretch correction is over the tolerance (SimConfig.tolerance), and a
# flier that no finger holds on up to `sweeps_max` while it is over twice that
# (constraints.sweeps_done; the sweeps in paper contact stop at `sweeps_tight`). From the
# first of those later sweeps whose correction is no smaller than the sweep's before it, the
# substep's sweeps run "constraints_now" in place of "constraints": the same projections, given
# the current positions where they read the substep's start ones (sweeps_on). A projection along
# the start direction (the paper model's SHAKE, constraints.shake_projection) keeps a swing's
# energy, but it is not a Gauss-Seidel step of one energy, and swept on it can diverge: 100
# sweeps a substep took an 18x18 sheet on four pins in gusts, without long-range attachments, to
# 258 % stretch, where along the current directions they hold it within 0.8 % (CPU, 2026-12-21).
# Sweeps that still converge keep the start directions: switching at the first later sweep
# whatever it corrected left a creased A4 sheet shaking at 8.6 mm/s for good, in a cycle of two
# frames, where with this rule it falls asleep. A quiet swing never sweeps
# past `iterations` and keeps its energy.
#
# Each stage is compiled in only where the scene uses it (its flag, of StepFlags). A design
# implements every stage once, from the stage files' value-level functions; a new constraint
# family needs nothing here (the "constraints" stage runs every family of the group's topology).
from dataclasses import dataclass

#: (stage, the StepFlags field that compiles it in, or None: always)
FRAME_START = (
    ("wind", "has_wind"),  # the frame's air impulse on every vertex (wind.py)
)
SUBSTEP = (
    ("verlet", None),  # position Verlet under gravity, the push and damping (integrate.py)
    ("frame_impact", None),  # a flier flying into the frame stops whole (board_contact.py)
    ("reset_multipliers", "xpbd"),  # XPBD multipliers start from zero each substep (constraints.py)
    ("bending", "primal"),  # the linear families' implicit step, in primal form (bending.py)
)
SWEEP = (
    ("constraints", None),  # every family's projection, Gauss-Seidel or Jacobi (constraints.py)
    ("long_range", "long_range"),  # long-range attachments to pins and fingers (constraints.py)
    ("paper_contact", "contacts"),  # other paper and the flier's own folds, with friction (paper_contact.py)
    ("board_contact", None),  # the board, ledge, frame and glass, with friction (board_contact.py)
)
FRAME_END = (
    ("sleep", "sleeping"),  # a flier still for long enough falls asleep (sleep.py)
)


@dataclass(frozen=True)
class StepFlags:
    """What a scene uses; one compiled kernel per distinct value (with the group's topology)."""

    has_wind: bool = False
    jacobi: bool = False
    xpbd: bool = False
    long_range: bool = False
    paper_attach: bool = False  #: the paper model's long-range attachments (constraints.attacher)
    sleeping: bool = False
    precision: str = "float32"
    carried: bool = False  #: compensated Verlet (integrate.carries): a group's own flag
    primal: bool = False  #: the topology has linear families (kernels/bending.py)
    converge: bool = False  #: sweep until the stretch corrections fall under the tolerance (SimConfig.tolerance)
    creases: bool = False  #: its paper creases: the bending stage reads the creases' force (kernels/crease.py)
    contacts: bool = False  #: paper-paper contacts in the sweeps (SimConfig.collisions; kernels/paper_contact.py)


def stages(section, flags: StepFlags, later: bool = False) -> tuple[str, ...]:
    """The stages of ``section`` (FRAME_START, SUBSTEP, SWEEP or FRAME_END) that ``flags`` use
    (``later``: of a sweep past `iterations`, "constraints" as "constraints_now")."""
    names = tuple(name for name, flag in section if flag is None or getattr(flags, flag))
    return tuple("constraints_now" if later and name == "constraints" else name for name in names)


def sweeps_on(flags: StepFlags, reads_start: bool) -> bool:
    """Whether the sweeps past `iterations` differ from the first ones: the solve converges and a
    family of the topology reads the substep's start positions (``reads_start``)."""
    return flags.converge and reads_start
