"""Codes shared by the Fortran kernels and Python: particle kinds, PPE roles, info codes.

The Fortran side defines them once, in ``mps_api`` (``api_constants`` returns them);
tests/test_kernel_constants.py asserts that these mirrors equal them.
"""

#: PPE roles (mps_ppe): unknown rows, Dirichlet (free surface), excluded (dummy particles)
ROLE_UNKNOWN, ROLE_DIRICHLET, ROLE_EXCLUDED = 0, 1, 2
#: particle kinds (mps_boundary), as stored in the run archive
KIND_FLUID, KIND_WALL, KIND_DUMMY = 0, 1, 2

#: the kernels' info codes and what each means to a user
INFO_MESSAGES = {
    1: "dim must be 2 or 3",
    2: "the radius must be positive and finite",
    3: "positions contain NaN or Inf",
    4: "two particles occupy the same position (zero distance inside the kernel radius)",
    5: "the CSR arrays are inconsistent (offsets must rise from 0 to nnz, indices lie in [0, n))",
    6: "the particles span too many cells for the neighbour grid (a particle far outside the domain?)",
    7: "array sizes are inconsistent",
    8: "PPE roles must be 0 (unknown), 1 (Dirichlet) or 2 (excluded), with nunknown matching",
}
