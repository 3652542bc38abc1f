# One frame of every flier of a grid shape, in one launch: one thread per flier runs all its
# substeps (wind, Verlet, `iterations` Gauss-Seidel sweeps of its constraints, board contact).
# The launch count per frame is one per grid shape, whatever the substep and iteration counts.
# Features a scene does not use (wind) and the square-root mode are compiled out through a
# cached kernel factory keyed by those flags (wp.static), so they cost nothing when off.
import functools

import warp as wp

from .board_contact import board_contact
from .constraints import constraint_projector
from .integrate import verlet_particle
from .wind import apply_wind


@functools.cache
def step_kernel(has_wind: bool, exact_sqrt: bool):
    """The fused step kernel specialised for a scene's features (cached per flag set)."""
    project_constraint = constraint_projector(exact_sqrt)

    @wp.kernel(module="unique")
    def step_fliers(
        # Model:
        nx: int,
        ny: int,
        con_i: wp.array(dtype=int),
        con_j: wp.array(dtype=int),
        con_kind: wp.array(dtype=int),
        rest: wp.array2d(dtype=float),
        z_floor: wp.array(dtype=float),
        bounds: wp.vec3,
        # Solver:
        substeps: int,
        iterations: int,
        h: float,
        damp: float,
        accel_h2: wp.vec3,
        max_move: float,
        # Control (wind):
        t0: float,
        wind_v0: wp.vec3,
        wind_amp: float,
        wind_coef: float,
        wind_modes: wp.array(dtype=wp.vec4),
        # State in/out:
        active: wp.array(dtype=int),
        inv_mass: wp.array2d(dtype=float),
        pos: wp.array2d(dtype=wp.vec3),
        prev: wp.array2d(dtype=wp.vec3),
    ):
        f = wp.tid()
        if active[f] == 0:
            return
        n = nx * ny
        n_con = con_i.shape[0]
        zf = z_floor[f]
        for s in range(substeps):
            if wp.static(has_wind):
                t = t0 + float(s) * h
                apply_wind(f, nx, ny, t, h, wind_v0, wind_amp, wind_coef, wind_modes, inv_mass, pos, prev)
            for p in range(n):
                verlet_particle(p, f, damp, accel_h2, max_move, inv_mass, pos, prev)
            for it in range(iterations):
                for c in range(n_con):
                    wp.static(project_constraint)(con_i[c], con_j[c], f, rest[con_kind[c], f], inv_mass, pos)
                for p in range(n):
                    pos[p, f] = board_contact(pos[p, f], zf, bounds)

    return step_fliers
