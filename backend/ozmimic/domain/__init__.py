"""Declarative dialog domains: acts, observation mapping, DBN variables and CPDs, panel.

>>> from ozmimic.domain import load_domain
>>> domain = load_domain("museum")
>>> domain.summary_of("respond_off-topic")
4
>>> domain.observation_for("negate", "offer_questions")
{'o_quest': 'noQuestion'}
"""

from ozmimic.domain.loader import available_domains, load_domain, parse_domain
from ozmimic.domain.spec import (
    PREVIOUS_PREFIX,
    Domain,
    DomainError,
    PanelButton,
    PanelGroup,
    SummaryAct,
    SystemAct,
    UserAct,
    Variable,
)

__all__ = [
    "PREVIOUS_PREFIX",
    "Domain",
    "DomainError",
    "PanelButton",
    "PanelGroup",
    "SummaryAct",
    "SystemAct",
    "UserAct",
    "Variable",
    "available_domains",
    "load_domain",
    "parse_domain",
]
