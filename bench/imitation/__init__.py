"""The service-level imitation benchmark (bench/service_imitation.py): scripted wizards,
simulated visitors, and the protocol that drives a real server through REST only."""

from bench.imitation.protocol import ProtocolConfig, RunResult, run_protocol
from bench.imitation.visitors import POPULATIONS, TrueState, make_visitor
from bench.imitation.wizards import WIZARDS, Choice, Wizard, get_wizard

__all__ = [
    "POPULATIONS",
    "WIZARDS",
    "Choice",
    "ProtocolConfig",
    "RunResult",
    "TrueState",
    "Wizard",
    "get_wizard",
    "make_visitor",
    "run_protocol",
]
