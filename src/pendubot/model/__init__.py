"""Layer 1: the Pendubot model of section II (parameters, equations, linearisation)."""

from .kinematics import forward_kinematics, link2_length
from .params import N_PARAMS, PARAM_FIELDS, PendubotParams
from .plant import NAMED_STATES, Pendubot, as_state, named_state, upright_angle_errors

__all__ = ["PendubotParams", "Pendubot", "PARAM_FIELDS", "N_PARAMS", "NAMED_STATES", "as_state",
           "named_state", "upright_angle_errors", "forward_kinematics",
           "link2_length"]
