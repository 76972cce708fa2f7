"""Network impairment between the stations: the spec and the per-direction model."""

from netem.model import REORDER_HOLD_S, Impairment, K
from netem.profile import NetemProfile, parse_profile
from netem.spec import NULL, NetemConfig, NetemError, from_table, parse_spec

__all__ = [
    "K",
    "NULL",
    "REORDER_HOLD_S",
    "Impairment",
    "NetemConfig",
    "NetemError",
    "NetemProfile",
    "from_table",
    "parse_profile",
    "parse_spec",
]
