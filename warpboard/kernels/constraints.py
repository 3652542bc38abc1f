# Stage: constraint projection. Distance constraints only, no springs (Provot 1995 for the
# structural / shear / bending set; Jakobsen 2001 for the projection). A constraint between
# x_i and x_j with rest length r and inverse masses w_i, w_j moves them along d = x_j - x_i:
#     x_i += w_i * k * d,   x_j -= w_j * k * d.
# exact:  k = (|d| - r) / (|d| (w_i + w_j))
# approx: Jakobsen's square-root-free form, as printed for equal masses:
#     delta *= r*r / (dot(delta, delta) + r*r) - 0.5;  x1 -= delta;  x2 += delta
#   i.e. k = -2 (r^2 / (|d|^2 + r^2) - 0.5) / (w_i + w_j), which agrees with the exact k to first
#   order in the stretch (a test checks both the agreement and the sign).
#   (computed as (|d|^2 - r^2) / ((|d|^2 + r^2) (w_i + w_j)), one division)
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .types import vec_types


# The approximate projection's one division. In float32 on CUDA it is the hardware's reciprocal
# and a product (rcp.approx.ftz: within 1 ulp, and 2 for the quotient). Flushing a denormal
# divisor to zero is safe: where the scale is kept, |d|^2 + r^2 is at least 1e-20 m^2, so
# (|d|^2 + r^2)(w_i + w_j) is denormal only if both particles weigh over 10^17 kg. That is 2
# instructions where an IEEE division is about 10 and a call to a slow path; __fdividef's
# denormal scaling would add 3. The CPU divides exactly. All designs share the function, so
# they agree with each other on a device.
@wp.func_native("""
#if defined(__CUDA_ARCH__)
float r;
asm("rcp.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(b));
return a * r;
#else
return a / b;
#endif
""")
def fast_divide(a: wp.float32, b: wp.float32) -> wp.float32: ...


@functools.cache
def distance_scales(scalar):
    """``(exact, approx)`` scale functions ``k(d, rest, w_sum)`` for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)

    # Both are branch-free (a select, not an if): in the register kernel a branch per constraint
    # splits the sweep into 226 basic blocks, which stops ptxas from overlapping one projection
    # with the next and costs a fifth of the sweep's instructions. Where the guard is false the
    # value is what the branch returned (0), so every design gets the same bits.
    @wp.func
    def distance_scale_exact(d: vec3, rest: scalar, w_sum: scalar):
        """Scale ``k`` of the exact projection; 0 for coincident particles (no direction)."""
        len2 = wp.dot(d, d)
        length = wp.sqrt(len2)
        return wp.where(len2 < scalar(1.0e-20), scalar(0.0), (length - rest) / (length * w_sum))

    @wp.func
    def distance_scale_approx(d: vec3, rest: scalar, w_sum: scalar):
        """Scale ``k`` of Jakobsen's approximate projection (no square root), as one division:
        (1 - 2 r^2 / denom) / w_sum = (denom - 2 r^2) / (denom * w_sum)."""
        r2 = rest * rest
        denom = wp.dot(d, d) + r2
        if wp.static(scalar == wp.float32):
            k = fast_divide(denom - scalar(2.0) * r2, denom * w_sum)
        else:
            k = (denom - scalar(2.0) * r2) / (denom * w_sum)
        return wp.where(denom < scalar(1.0e-20), scalar(0.0), k)

    return distance_scale_exact, distance_scale_approx


@functools.cache
def constraint_projector(exact_sqrt: bool, scalar=wp.float32):
    """The Gauss-Seidel projection of one constraint, with the square root compiled in or out."""
    _, vec3, _ = vec_types(scalar)
    exact, approx = distance_scales(scalar)
    scale = exact if exact_sqrt else approx

    @wp.func
    def project_constraint(
        i: int,
        j: int,
        f: int,
        rest: scalar,
        inv_mass: wp.array2d(dtype=scalar),
        pos: wp.array2d(dtype=vec3),
    ):
        """Project one distance constraint of flier ``f`` in place."""
        wi = inv_mass[i, f]
        wj = inv_mass[j, f]
        w_sum = wi + wj
        if w_sum > scalar(0.0):
            xi = pos[i, f]
            xj = pos[j, f]
            d = xj - xi
            k = wp.static(scale)(d, rest, w_sum)
            pos[i, f] = xi + (wi * k) * d
            pos[j, f] = xj - (wj * k) * d

    return project_constraint
