"""Warp kernels of warpboard, grouped by stage.

- :mod:`.integrate`: Verlet integration (Jakobsen 2001).
- :mod:`.constraints`: distance-constraint projection (Jakobsen 2001; Provot 1995).
- :mod:`.board_contact`: the board, its ledge, its frame and its glass; a flier that strikes the
  frame faster than 2 % of a cell a substep stops as a body at the time of impact.
- :mod:`.wind`: drag of a gusty wind on each vertex, by the area and normal of its triangles.
- :mod:`.grab`: kinematic particles held by fingers and pins.
- :mod:`.sleep`: resting fliers fall asleep; paper at rest turned over or crushed flat buckles out.
- :mod:`.restore`: paper tangled through itself or crushed is put back into its shape.
- :mod:`.edit`: writing fliers into, and reading them out of, the device arrays.
- :mod:`.frame`: the stages of a frame and their order, written once for every design.
- :mod:`.types`: the structs every step kernel takes (a group's model, state, control, parameters).
- :mod:`.step`: the generic design: a thread per flier in memory, one launch per group and frame.
- :mod:`.step_unrolled`: the same, generated per grid shape with the flier in registers (CUDA default).
- :mod:`.step_tiled`: the same, one thread block per flier in shared memory (``kernel="tiled"``).
- :mod:`.collide`: paper-paper proximity and continuous collision (``collisions=True``).
"""
