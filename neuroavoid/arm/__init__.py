"""Stage 2: the arm (the adapter that gives link segments and Jacobians from MuJoCo, the chain
and links derived from any MJCF arm, the capsule fit, the PA10-7C data).  Uses
:mod:`neuroavoid.geometry`."""
