"""Stage 1 of a tick: obstacle geometry in the world (polytopes ``A x <= e``, exact spheres and
capsules, the frames that place them in a model).  Depends on nothing of the package but
:mod:`neuroavoid.errors`."""
