# Vector types of each floating-point precision the kernels are compiled for.
import functools

import warp as wp


@functools.cache
def vec_types(scalar):
    """``(vec2, vec3, vec4)`` of ``scalar`` (wp.float32 or wp.float64)."""
    return wp.types.vector(2, scalar), wp.types.vector(3, scalar), wp.types.vector(4, scalar)


def scalar_type(precision: str):
    """Warp scalar type of a :class:`~warpboard.SimConfig` precision name."""
    return {"float32": wp.float32, "float64": wp.float64}[precision]
