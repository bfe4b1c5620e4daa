"""Code emitters: a compiled Network written out as a standalone controller for some target."""

from reflexc.emit.python import emit_python

__all__ = ["emit_python"]
