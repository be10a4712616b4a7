"""Layer 1: the Pendubot model of section II (parameters, equations, linearisation)."""

from .kinematics import forward_kinematics, link2_length
from .params import N_PARAMS, PARAM_FIELDS, PendubotParams
from .plant import UPRIGHT, Pendubot, as_state

__all__ = ["PendubotParams", "Pendubot", "PARAM_FIELDS", "N_PARAMS", "UPRIGHT", "as_state",
           "forward_kinematics", "link2_length"]
