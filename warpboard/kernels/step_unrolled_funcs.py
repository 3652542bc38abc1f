# Register-value building blocks of the unrolled step kernel (step_unrolled.py): the same
# formulas as integrate.py, constraints.py, board_contact.py and wind.py, on values rather than
# array slots. float32 only.
import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .wind import drag_limit, gust_field

gust_velocity = gust_field(wp.float32)  # the gust field of wind.py


@wp.func
def verlet(x: wp.vec3, q: wp.vec3, w: float, damp: float, accel_h2: wp.vec3, max_move: float):
    """One Verlet step of a particle: returns (new position, new previous position)."""
    if w > 0.0:
        move = damp * (x - q) + accel_h2
        n = wp.length(move)
        if n > max_move:
            move = move * (max_move / n)
        if not wp.isfinite(n):
            move = wp.vec3(0.0, 0.0, 0.0)
        return x + move, x
    return x, q


@wp.func
def pair_scale_exact(d: wp.vec3, rest: float, wi: float, wj: float):
    """Scale ``k`` of the exact projection (0 for two kinematic or coincident particles)."""
    w_sum = wi + wj
    len2 = wp.dot(d, d)
    if w_sum <= 0.0 or len2 < 1.0e-20:
        return 0.0
    length = wp.sqrt(len2)
    return (length - rest) / (length * w_sum)


@wp.func
def pair_scale_approx(d: wp.vec3, rest: float, wi: float, wj: float):
    """Scale ``k`` of Jakobsen's approximate projection (no square root)."""
    w_sum = wi + wj
    r2 = rest * rest
    denom = wp.dot(d, d) + r2
    if w_sum <= 0.0 or denom < 1.0e-20:
        return 0.0
    return (1.0 - 2.0 * r2 / denom) / w_sum


@wp.func
def board_contact(x: wp.vec3, z_floor: float, bounds: wp.vec3):
    return wp.vec3(wp.clamp(x[0], 0.0, bounds[0]), wp.clamp(x[1], 0.0, bounds[1]), wp.clamp(x[2], z_floor, bounds[2]))


@wp.func
def triangle_drag(x0: wp.vec3, x1: wp.vec3, x2: wp.vec3, q0: wp.vec3, q1: wp.vec3, q2: wp.vec3,
                  v_air: wp.vec3, coef_h2: float, inv_h: float):
    """Drag of one triangle (see wind.py): returns (normal n, impulse * h / 3 per unit inverse
    mass along n, its cap)."""
    e = wp.cross(x1 - x0, x2 - x0)
    a2 = wp.length(e)
    if a2 > 1.0e-12:
        n = e / a2
        v_tri = ((x0 - q0) + (x1 - q1) + (x2 - q2)) * (inv_h / 3.0)
        vn = wp.dot(v_air - v_tri, n)
        return n, coef_h2 * 0.5 * a2 * vn * wp.abs(vn), wp.abs(vn) / inv_h
    return wp.vec3(0.0, 0.0, 0.0), 0.0, 0.0

