"""Physical facts of the simulated setup, each stated once: gravity and the conveyor pad.

Every world that simulates the conveyor (the trial's world, the floating-gripper grasp
evaluation, the motion-aware data collection) and every model of it (the planning scene,
task layout) reads them from here.
"""

from __future__ import annotations

#: Gravitational acceleration (m/s^2), along -z of the world frame.
GRAVITY_MPS2 = 9.8

#: The conveyor pad: a box (m, full size x, y, z) the object rides on.
PAD_SIZE_M = (0.10, 0.10, 0.02)
#: Half the pad's height (m): the pad's centre is this far below its top face.
PAD_HALF_HEIGHT_M = 0.5 * PAD_SIZE_M[2]
#: Top slab: length along the path, width across it, thickness (m) (the paper; the
#: original's code built it 8 cm wide: the ``slab_width_m`` option).
SLAB_SIZE_M = (1.0, 0.10, 0.02)
#: The pad's mass (kg) and its lateral friction coefficient with the object.
PAD_MASS_KG = 0.1
PAD_FRICTION = 1.0
#: Largest force (N) of the constraint that drags the pad along its path.
PAD_MAX_FORCE_N = 500.0

#: Iterations of PyBullet's constraint solver per physics step (the original's 150): the
#: grasp databases and the motion-aware data were built with it; a trial may take fewer
#: (the ``solver_iterations`` option).
SOLVER_ITERATIONS = 150
