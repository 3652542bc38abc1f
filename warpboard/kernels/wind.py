# Stage: wind. Gusty air drag on each triangle of a flier, by its area and the air's velocity
# relative to the triangle along its normal (a flat plate's pressure drag):
#     F = 0.5 * rho * C_d * A * (v_rel . n) |v_rel . n| n, shared equally by its three vertices.
# The gust field is a sum of travelling sine waves with seeded phases (deterministic), sampled
# at the flier's centre. Like the seed, the drag is evaluated once per frame (the gusts vary over
# about a second, far slower than a frame): its impulse a * dt enters Verlet at the frame's first
# substep as a change of the previous position, x_prev -= a h dt, which raises the velocity by
# a dt. Evaluating it every substep instead costs as much as a constraint sweep per substep.
# Explicit quadratic drag overshoots when a dt is large against the paper's inertia (light
# paper, strong wind); the impulse is therefore limited so that it brings each vertex at most to
# the air's speed along the normal, which keeps it stable at any frame time.
import functools
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .sleep import AWAKE, HELD
from .types import vec_types

GUST_MODES = 4  # sine waves per velocity component
GUST_NORM = (GUST_MODES / 2.0) ** -0.5  # a sum of GUST_MODES unit sines has variance GUST_MODES / 2


@wp.func
def drag_limit(s: Any, cap: Any):
    """``s`` clamped to ``[-cap, cap]``: an explicit quadratic drag impulse never overshoots."""
    return wp.clamp(s, -cap, cap)


@functools.cache
def gust_field(scalar):
    """``gust_velocity(x, t, v0, amp, modes)`` for ``scalar`` precision."""
    _, vec3, vec4 = vec_types(scalar)

    @wp.func
    def gust_velocity(x: vec3, t: scalar, v0: vec3, amp: scalar, modes: wp.array(dtype=vec4)):
        """Air velocity (m/s) at ``x`` and time ``t``: ``v0 + amp * g(x, t)``; ``modes`` holds
        ``3 * GUST_MODES`` waves (kx, ky, omega, phase), ``GUST_MODES`` per component."""
        g = vec3(scalar(0.0), scalar(0.0), scalar(0.0))
        for c in range(3):
            s = scalar(0.0)
            for k in range(GUST_MODES):
                m = modes[c * GUST_MODES + k]
                s += wp.sin(m[0] * x[0] + m[1] * x[1] - m[2] * t + m[3])
            g[c] = s
        return v0 + (amp * scalar(GUST_NORM)) * g

    return gust_velocity


@functools.cache
def triangle_drag_func(scalar):
    """``triangle_drag(x0, x1, x2, q0, q1, q2, v_air, coef_h2, inv_h)`` for ``scalar`` precision:
    returns the triangle's unit normal ``n``, the impulse times h / 3 along ``n`` per unit inverse
    mass ``c``, and its cap (apply ``x_prev -= drag_limit(w * c, cap) * n`` to each vertex)."""
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def triangle_drag(x0: vec3, x1: vec3, x2: vec3, q0: vec3, q1: vec3, q2: vec3, v_air: vec3,
                      coef_h2: scalar, inv_h: scalar):
        e = wp.cross(x1 - x0, x2 - x0)  # 2 * area * normal
        a2 = wp.length(e)
        if a2 > scalar(1.0e-12):
            n = e / a2
            v_tri = ((x0 - q0) + (x1 - q1) + (x2 - q2)) * (inv_h / scalar(3.0))
            vn = wp.dot(v_air - v_tri, n)
            # the cap: drag brings a vertex at most to the air's normal speed, stable at any dt
            return n, coef_h2 * scalar(0.5) * a2 * vn * wp.abs(vn), wp.abs(vn) / inv_h
        return vec3(scalar(0.0), scalar(0.0), scalar(0.0)), scalar(0.0), scalar(0.0)

    return triangle_drag


@functools.cache
def wind_stage(scalar):
    """``apply_wind`` for ``scalar`` precision."""
    _, vec3, vec4 = vec_types(scalar)
    gust_velocity = gust_field(scalar)
    triangle_drag = triangle_drag_func(scalar)

    @wp.func
    def wind_triangle(
        i0: int,
        i1: int,
        i2: int,
        f: int,
        v_air: vec3,
        coef_h2: scalar,
        inv_h: scalar,
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
        prev: wp.array2d(dtype=vec3),
    ):
        """Apply the drag of one triangle; ``coef_h2 = 0.5 * rho * C_d * h * dt / 3``."""
        n, c, cap = wp.static(triangle_drag)(pos[i0, f], pos[i1, f], pos[i2, f], prev[i0, f], prev[i1, f],
                                             prev[i2, f], v_air, coef_h2, inv_h)
        prev[i0, f] = prev[i0, f] - drag_limit(inv_mass[i0, f] * c, cap) * n
        prev[i1, f] = prev[i1, f] - drag_limit(inv_mass[i1, f] * c, cap) * n
        prev[i2, f] = prev[i2, f] - drag_limit(inv_mass[i2, f] * c, cap) * n

    @wp.func
    def apply_wind(
        f: int,
        nx: int,
        ny: int,
        t: scalar,
        h: scalar,
        dt: scalar,
        v0: vec3,
        amp: scalar,
        coef: scalar,
        modes: wp.array(dtype=vec4),
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
        prev: wp.array2d(dtype=vec3),
    ):
        """The impulse of the wind over a frame of ``dt`` seconds at time ``t`` on every triangle of
        flier ``f``, for a substep of ``h`` seconds."""
        n = nx * ny
        centre = (pos[0, f] + pos[nx - 1, f] + pos[n - nx, f] + pos[n - 1, f]) * scalar(0.25)
        v_air = wp.static(gust_velocity)(centre, t, v0, amp, modes)
        coef_h2 = coef * h * dt / scalar(3.0)
        inv_h = scalar(1.0) / h
        for r in range(ny - 1):
            for c in range(nx - 1):
                a = r * nx + c
                wind_triangle(a, a + 1, a + nx + 1, f, v_air, coef_h2, inv_h, inv_mass, pos, prev)
                wind_triangle(a, a + nx + 1, a + nx, f, v_air, coef_h2, inv_h, inv_mass, pos, prev)

    return apply_wind


@wp.kernel(enable_backward=False)
def wind_fliers(
    nx: int,
    ny: int,
    clock: wp.array(dtype=float),
    h: float,
    substeps: int,
    wind_v0: wp.vec3,
    wind_amp: float,
    wind_coef: float,
    wind_modes: wp.array(dtype=wp.vec4),
    active: wp.array(dtype=int),
    inv_mass: wp.array2d(dtype=float),
    pos: wp.array2d(dtype=wp.vec3),
    prev: wp.array2d(dtype=wp.vec3),
):
    """The frame's wind impulse on every awake flier of a group, one thread per flier, as its own
    launch before a step kernel without a wind stage (the tiled one): the same function and order
    as the fused kernels' first stage (float32)."""
    f = wp.tid()
    state = active[f]
    if state != AWAKE and state != HELD:
        return
    wp.static(wind_stage(wp.float32))(f, nx, ny, clock[0], h, h * float(substeps), wind_v0, wind_amp, wind_coef,
                                      wind_modes, inv_mass, pos, prev)
