"""Layer 2: the exosystem that generates the reference ``y_ref = Q w``, ``dw/dt = S w``."""

from .exosystem import Exosystem

__all__ = ["Exosystem"]
