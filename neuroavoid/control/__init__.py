"""Stage 3: the controller (configuration, smoothing, self-collision pairs, the compiled tick
with its C sources, and :class:`~neuroavoid.control.controller.Controller`).  Uses
:mod:`neuroavoid.geometry` and :mod:`neuroavoid.arm`."""
