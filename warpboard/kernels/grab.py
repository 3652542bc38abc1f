# Stage: grabs and pins. A grabbed particle is kinematic (inverse mass zero) and is placed at its
# finger's target, lifted a little above the board, with zero velocity (the seed's technique).
# A pinned particle is kinematic too and is pressed onto the board where it was pinned.
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients: half the code to compile


@wp.kernel
def hold_particles(
    # Control:
    slots: wp.array(dtype=int),
    particles: wp.array(dtype=int),
    targets: wp.array(dtype=Any),
    # State out:
    pos: wp.array2d(dtype=Any),
    prev: wp.array2d(dtype=Any),
):
    """Place each held particle at its target with zero velocity."""
    k = wp.tid()
    p = particles[k]
    f = slots[k]
    pos[p, f] = targets[k]
    prev[p, f] = targets[k]


@wp.kernel
def set_kinematic(
    # Control:
    slots: wp.array(dtype=int),
    particles: wp.array(dtype=int),
    inv_mass_in: wp.array(dtype=Any),
    press: wp.array(dtype=int),
    # Model:
    z_floor: wp.array(dtype=Any),
    # State out:
    inv_mass: wp.array2d(dtype=Any),
    pos: wp.array2d(dtype=Any),
    prev: wp.array2d(dtype=Any),
):
    """Set particles' inverse masses and zero their velocity; ``press`` puts them on the board."""
    k = wp.tid()
    p = particles[k]
    f = slots[k]
    inv_mass[p, f] = inv_mass_in[k]
    x = pos[p, f]
    if press[k] != 0:
        x[2] = z_floor[f]
    pos[p, f] = x
    prev[p, f] = x


def launch_hold(slots, particles, targets, pos, prev):
    """Launch :func:`hold_particles`; nothing when no particle is held."""
    if slots.shape[0] == 0:
        return
    wp.launch(hold_particles, dim=slots.shape[0], inputs=[slots, particles, targets], outputs=[pos, prev],
              device=pos.device)
