"""The solve of the PPE with scipy (and pyamg): the solver's settings, the AMG hierarchy kept across
steps, and the clipping of negative pressure after the solve."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from mpsval.method import ppe
from mpsval.method.settings import Setting


class PressureSolve:
    """Solves one step's PPE over the unknowns of ``n_pressure`` particles, preconditioned by the AMG
    hierarchy of an earlier step where the solver is amg (ppe.HierarchyCache)."""

    settings = (
        Setting("ppe_solver", "amg",
                "direct (SuperLU), cg (Jacobi-preconditioned CG) or amg (CG with one smoothed-aggregation V-cycle)",
                choices=ppe.SOLVERS),
        Setting("ppe_smoother", "gauss-seidel",
                "the smoother of the amg V-cycle's fine level: pyamg's gauss-seidel (sequential), or the threaded "
                "l1-jacobi or l1-gauss-seidel (Gauss-Seidel in fixed row blocks; Baker et al. 2011), the same at any "
                "thread count", choices=ppe.SMOOTHERS),
        Setting("ppe_hierarchy_reuse", "whole",
                "what the amg hierarchy kept from an earlier step gives a later PPE: whole, every level (the earlier "
                "matrix smoothed); coarse-levels, the later matrix as its fine level below which the kept coarse "
                "levels stand", choices=ppe.HIERARCHY_REUSES),
        Setting("ppe_tolerance", 1.0e-6, "relative residual of the iterative solvers", 1e-15, 1e-2),
        Setting("ppe_max_iterations", 2000, "iterations before an iterative solve is refused", 1, 10**6, integer=True),
        Setting("clip_negative_pressure", True,
                "negative pressures set to 0 after the solve, as standard MPS codes do, so that the free surface "
                "does not pull fluid"),
    )

    def __init__(self, options, n_pressure: int):
        self.options = options
        self.hierarchy = ppe.HierarchyCache(n_pressure, smoother=options.ppe_smoother, reuse=options.ppe_hierarchy_reuse)

    def solve(self, matrix: sp.csr_matrix, rhs: np.ndarray, guess: np.ndarray, compressibility_shift: float,
              rows: np.ndarray) -> ppe.PPESolution:
        """(laplacian - shift I) p = rhs over the unknowns ``rows`` (PPEError if it cannot be solved)."""
        options = self.options
        return ppe.solve(matrix, rhs, options.ppe_solver, options.ppe_tolerance, options.ppe_max_iterations,
                         guess=guess, compressibility_shift=compressibility_shift, reuse=(self.hierarchy, rows),
                         smoother=options.ppe_smoother)

    def clip(self, p: np.ndarray) -> None:
        """Negative pressures to 0, in place, where the options say so."""
        if self.options.clip_negative_pressure:
            np.maximum(p, 0.0, out=p)
