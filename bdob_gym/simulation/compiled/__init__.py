"""The compiled fast path of the simulation: whole control steps with no Python between physics, sensors,
nominal model and controller (numba calling libmujoco through ctypes), with the arithmetic of the stepped
path (`bdob_gym.simulation.loop.ArmSimulation.step`), bit for bit (tested).

- `libmujoco`: the shared library, the C functions the kernels call and the struct layout they read;
- `free`: control steps away from contacts (`free_block`, one RK4 step per control step);
- `contact`: control steps of a contact event (`contact_block`, fine substeps and contact labels);
- `mj_nominal`: the controller's nominal terms from a MuJoCo copy of the nominal model (`MjNominal`).

The laws these kernels share with the controller and the nominal model are below the simulation:
`bdob_gym.kernels` (references, computed torque) and `bdob_gym.friction` (the smooth Coulomb law).
"""
