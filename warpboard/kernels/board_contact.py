# Stage: board contact. The board is the plane z = 0 seen from +z; a flier rests on it at its
# stacking height z_floor (a paper thickness above the fliers beneath it). The board's frame
# keeps particles in 0 <= x <= width and y <= height, the ledge along its bottom edge stops
# them at y = 0, and the glass at z = depth stops them leaving toward the viewer. The push
# toward the board is an acceleration added in the integration stage.
import warp as wp


@wp.func
def board_contact(x: wp.vec3, z_floor: float, bounds: wp.vec3):
    """Clamp ``x`` into the board's box ``[0, bounds.x] x [0, bounds.y] x [z_floor, bounds.z]``."""
    return wp.vec3(
        wp.clamp(x[0], 0.0, bounds[0]),
        wp.clamp(x[1], 0.0, bounds[1]),
        wp.clamp(x[2], z_floor, bounds[2]),
    )
