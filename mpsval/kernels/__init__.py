"""The kernel layer: typed wrappers over the Fortran/OpenMP extension (:mod:`.compiled`, with the
checks and calls they share in :mod:`._calls`), their readable NumPy twins (:mod:`.twins`), the
argument checks and CSR list type they share (:mod:`.arrays`) and the codes mirrored from the
Fortran side (:mod:`.constants`).

Only :mod:`.compiled` and :mod:`._calls` import the extension, so the twins run without it.
"""
