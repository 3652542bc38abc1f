# Stage: board contact. The board is the plane z = 0 seen from +z; a flier rests on it at its
# stacking height z_floor (a paper thickness above the fliers beneath it). The board's frame
# keeps particles in 0 <= x <= width and y <= height, the ledge along its bottom edge stops
# them at y = 0, and the glass at z = depth stops them leaving toward the viewer. The push
# toward the board is an acceleration added in the integration stage.
import functools

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile

from .types import vec_types


@functools.cache
def board_contact_func(scalar):
    """``board_contact(x, z_floor, bounds)`` for ``scalar`` precision."""
    _, vec3, _ = vec_types(scalar)

    @wp.func
    def board_contact(x: vec3, z_floor: scalar, bounds: vec3):
        """Clamp ``x`` into the board's box ``[0, bounds.x] x [0, bounds.y] x [z_floor, bounds.z]``."""
        return vec3(
            wp.clamp(x[0], scalar(0.0), bounds[0]),
            wp.clamp(x[1], scalar(0.0), bounds[1]),
            wp.clamp(x[2], z_floor, bounds[2]),
        )

    return board_contact
