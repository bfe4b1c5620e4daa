"""The `.rfx` spec language: `load_spec` and `parse_spec` turn a spec into the immutable model."""

from reflexc.spec.model import Spec
from reflexc.spec.parser import MAX_SPEC_BYTES, load_spec, parse_spec

__all__ = ["MAX_SPEC_BYTES", "Spec", "load_spec", "parse_spec"]
