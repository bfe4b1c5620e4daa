"""reflexc: learn a reflexion-based robot controller from logged movements and compile it."""

__version__ = "0.1.0"
