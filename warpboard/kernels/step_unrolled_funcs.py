# Register-value building blocks of the unrolled step kernel (step_unrolled.py): the stage
# files' own value-level functions, taken at float32, so that the formulas exist once.
import warp as wp

from .bending import BEND_OMEGA, bending_funcs  # noqa: F401 (BEND_OMEGA: used by generated code)
from .board_contact import board_contact_func, frame_impact_funcs
from .constraints import MAX_ATTACH, attacher, sweeps_done, sweeps_turn  # noqa: F401 (MAX_ATTACH, sweeps_done, sweeps_turn: used by generated code)
from .integrate import carried_sum, verlet_move
from .sleep import ASLEEP, AWAKE, HELD, settle  # noqa: F401 (used by generated code)
from .wind import gust_field, tri_cross_func, vertex_drag_func

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

gust_velocity = gust_field(wp.float32)
tri_cross = tri_cross_func(wp.float32)
vertex_drag = vertex_drag_func(wp.float32)
board_contact = board_contact_func(wp.float32)
frame_allow, frame_reach, frame_impact_move = frame_impact_funcs(wp.float32)
_move = verlet_move(wp.float32)
carried = carried_sum(wp.float32)
_, _, grid_distance, pair_slack, attach_paper = attacher(wp.float32, True)
attach_chords = attacher(wp.float32, False)[4]
(stiffness_h2, descent_direction, descent_terms, descent_motion, descent_step, descent_move, relax, _,
 crease_load) = bending_funcs(wp.float32)
step_move = _move  # the Verlet move alone: the impact takes its reach before the step (step_unrolled.py)


@wp.func
def verlet(x: wp.vec3, q: wp.vec3, w: float, damp: float, accel_h2: wp.vec3, max_move: float):
    """One Verlet step of a particle: returns (new position, new previous position); kinematic
    ones (w = 0) glide on at their own velocity (integrate.py; selects)."""
    moving = w > 0.0
    return wp.where(moving, x + _move(x, q, damp, accel_h2, max_move), x + (x - q)), x


@wp.func
def verlet_carried(x: wp.vec3, q: wp.vec3, c: wp.vec3, w: float, damp: float, accel_h2: wp.vec3, max_move: float):
    """``verlet`` as a compensated sum (integrate.py): returns (new position, new previous
    position, new carry)."""
    moving = w > 0.0
    y, cy = carried(x, _move(x, q, damp, accel_h2, max_move), c)
    return wp.where(moving, y, x + (x - q)), x, wp.where(moving, cy, c)
