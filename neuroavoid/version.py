"""The package's version (one place: ``neuroavoid.__version__`` and the campaign rows read it)."""

__version__ = "0.1.0"
