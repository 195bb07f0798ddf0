"""Numpy references of the compiled tick's concepts (the GPNN, the IDNN, the escape rows, the
velocity controller, the self-collision rows), for the tests and the scripts.  Nothing at run
time imports them; they run on numpy alone (the C kernels are what they check)."""
