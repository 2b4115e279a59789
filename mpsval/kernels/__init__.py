"""The kernel layer: typed wrappers over the Fortran/OpenMP extension (:mod:`.compiled`), their
readable NumPy twins (:mod:`.twins`), the argument checks and CSR list type they share
(:mod:`.arrays`) and the codes mirrored from the Fortran side (:mod:`.constants`).

Only :mod:`.compiled` imports the extension, so the twins run without it.
"""
