# Stage: constraint projection. Distance constraints only, no springs (Provot 1995 for the
# structural / shear / bending set; Jakobsen 2001 for the projection). A constraint between
# x_i and x_j with rest length r and inverse masses w_i, w_j moves them along d = x_j - x_i:
#     x_i += w_i * k * d,   x_j -= w_j * k * d.
# exact:  k = (|d| - r) / (|d| (w_i + w_j))
# approx: Jakobsen's square-root-free form, as printed for equal masses:
#     delta *= r*r / (dot(delta, delta) + r*r) - 0.5;  x1 -= delta;  x2 += delta
#   i.e. k = -2 (r^2 / (|d|^2 + r^2) - 0.5) / (w_i + w_j), which agrees with the exact k to first
#   order in the stretch (a test checks both the agreement and the sign).
import functools

import warp as wp


@wp.func
def distance_scale_exact(d: wp.vec3, rest: float, w_sum: float):
    """Scale ``k`` of the exact projection; 0 for coincident particles (no direction)."""
    len2 = wp.dot(d, d)
    if len2 < 1.0e-20:
        return 0.0
    length = wp.sqrt(len2)
    return (length - rest) / (length * w_sum)


@wp.func
def distance_scale_approx(d: wp.vec3, rest: float, w_sum: float):
    """Scale ``k`` of Jakobsen's approximate projection (no square root)."""
    r2 = rest * rest
    denom = wp.dot(d, d) + r2
    if denom < 1.0e-20:
        return 0.0
    return (1.0 - 2.0 * r2 / denom) / w_sum


@functools.cache
def constraint_projector(exact_sqrt: bool):
    """The Gauss-Seidel projection of one constraint, with the square root compiled in or out."""
    scale = distance_scale_exact if exact_sqrt else distance_scale_approx

    @wp.func
    def project_constraint(
        i: int,
        j: int,
        f: int,
        rest: float,
        inv_mass: wp.array2d(dtype=float),
        pos: wp.array2d(dtype=wp.vec3),
    ):
        """Project one distance constraint of flier ``f`` in place."""
        wi = inv_mass[i, f]
        wj = inv_mass[j, f]
        w_sum = wi + wj
        if w_sum > 0.0:
            xi = pos[i, f]
            xj = pos[j, f]
            d = xj - xi
            k = wp.static(scale)(d, rest, w_sum)
            pos[i, f] = xi + (wi * k) * d
            pos[j, f] = xj - (wj * k) * d

    return project_constraint
