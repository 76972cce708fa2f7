"""The human-correction side of P2: the LWPR-learned interaction term H of the DMP, P2 (10)-(11),
and the operator's shared control through the correction dynamics, P2 (21)-(22)."""

from student_station.correction.coupling import HumanCoupling
from student_station.correction.lwpr import ALPHA_X, LWPR1D, LWPRConfig, phase_fields
from student_station.correction.shared import (
    CorrectionDynamics,
    CorrectionDynamicsConfig,
    SharedControl,
    SharedControlConfig,
)

__all__ = [
    "ALPHA_X",
    "LWPR1D",
    "CorrectionDynamics",
    "CorrectionDynamicsConfig",
    "HumanCoupling",
    "LWPRConfig",
    "SharedControl",
    "SharedControlConfig",
    "phase_fields",
]
