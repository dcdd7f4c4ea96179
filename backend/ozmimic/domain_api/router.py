"""/api/v1/domain: what the wizard's buttons and belief bars are made of."""

from __future__ import annotations

from fastapi import APIRouter

from ozmimic.auth.deps import AnyRole
from ozmimic.domain import Domain
from ozmimic.domain_api.runtime import RuntimeDep
from ozmimic.domain_api.schemas import (
    DomainInfo,
    PanelButtonInfo,
    PanelGroupInfo,
    SummaryActInfo,
    SystemActInfo,
    UserActInfo,
    VariableInfo,
)

router = APIRouter(prefix="/api/v1", tags=["domain"])


def domain_info(domain: Domain) -> DomainInfo:
    return DomainInfo(
        name=domain.name,
        description=domain.description,
        end_act=domain.end_act,
        system_acts=[
            SystemActInfo(
                name=a.name,
                action_class=a.action_class,
                summary=a.summary,
                summary_name=domain.summary_name_of(a.name),
                label=a.label,
                shortcut=a.shortcut,
                description=a.description,
                supervised="confirm" if a.supervised == "confirm" else "countdown",
                countdown_seconds=a.countdown_seconds,
            )
            for a in domain.system_acts
        ],
        user_acts=[UserActInfo(name=a.name, description=a.description) for a in domain.user_acts],
        summary_acts=[
            SummaryActInfo(id=s.id, name=s.name, description=s.description)
            for s in domain.summary_acts
        ],
        panel=[
            PanelGroupInfo(
                title=g.title,
                summary=g.summary,
                buttons=[
                    PanelButtonInfo(id=b.id, act=b.act, text=b.text, shortcut=b.shortcut)
                    for b in g.buttons
                ],
            )
            for g in domain.panel
        ],
        variables=[
            VariableInfo(name=v.name, kind=v.kind, states=list(v.states), parents=list(v.parents))
            for v in domain.variables.values()
        ],
    )


@router.get("/domain", operation_id="getDomain", response_model=DomainInfo)
def get_domain(_: AnyRole, runtime: RuntimeDep) -> DomainInfo:
    """The served dialog domain (any role)."""
    return domain_info(runtime.domain)
