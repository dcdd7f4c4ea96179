"""Read and validate a dialog domain file (TOML) into a `Domain`.

Every problem is a `DomainError` whose message starts with the file and names the
variable (or act) and what is wrong, so that a researcher editing a domain file can
fix it without reading this code.
"""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ozmimic.domain.spec import (
    PREVIOUS_PREFIX,
    VARIABLE_KINDS,
    Domain,
    DomainError,
    PanelButton,
    PanelGroup,
    SummaryAct,
    SystemAct,
    UserAct,
    Variable,
)

DOMAINS_DIR = Path(__file__).resolve().parent / "domains"
ROW_SUM_TOLERANCE = 1e-6
WILDCARD = "*"
HISTORY_RULES = ("last_said",)


def available_domains() -> list[str]:
    """Names of the domains shipped with ozmimic (usable with `load_domain(name)`)."""
    return sorted(path.stem for path in DOMAINS_DIR.glob("*.toml"))


def load_domain(name_or_path: str | Path) -> Domain:
    """Load a shipped domain by name ("museum") or a domain file by path, validated."""
    path = Path(name_or_path)
    if not (isinstance(name_or_path, Path) or path.suffix == ".toml" or path.exists()):
        path = DOMAINS_DIR / f"{name_or_path}.toml"
        if not path.exists():
            known = ", ".join(available_domains())
            raise DomainError(f"unknown domain {name_or_path!r}; shipped domains: {known}")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise DomainError(f"{path}: cannot read the domain file: {error}") from error
    return parse_domain(text, source=str(path))


def parse_domain(text: str, source: str = "<string>") -> Domain:
    """Validate the TOML text of a domain file; `source` names it in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise DomainError(f"{source}: not valid TOML: {error}") from error
    return _DomainParser(data, source).parse()


class _DomainParser:
    def __init__(self, data: dict[str, Any], source: str) -> None:
        self.data = data
        self.source = source

    def fail(self, where: str, problem: str) -> DomainError:
        return DomainError(f"{self.source}: {where}: {problem}")

    def require(self, table: Mapping[str, Any], key: str, where: str, kind: type) -> Any:
        if key not in table:
            raise self.fail(where, f"missing required key {key!r}")
        value = table[key]
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise self.fail(where, f"{key!r} must be a {kind.__name__}, got {value!r}")
        return value

    def parse(self) -> Domain:
        name = self.require(self.data, "name", "domain", str)
        summary_acts = self.parse_summary_acts()
        system_acts = self.parse_system_acts(summary_acts)
        act_names = {act.name for act in system_acts}
        end_act = self.require(self.data, "end_act", "domain", str)
        if end_act not in act_names:
            raise self.fail("end_act", f"unknown act {end_act!r}; not a system act")
        variables = self.parse_variables(summary_acts)
        user_acts = self.parse_user_acts(act_names, variables)
        panel = self.parse_panel(system_acts, summary_acts)
        return Domain(
            name=name,
            description=str(self.data.get("description", "")),
            summary_acts=summary_acts,
            system_acts=system_acts,
            user_acts=user_acts,
            variables=variables,
            panel=panel,
            end_act=end_act,
            source=self.source,
        )

    # --- acts ------------------------------------------------------------------------
    def tables(self, key: str) -> list[dict[str, Any]]:
        value = self.data.get(key)
        if not isinstance(value, list) or not value:
            raise self.fail("domain", f"needs a non-empty [[{key}]] list")
        for index, item in enumerate(value):
            if not isinstance(item, dict):
                raise self.fail(f"{key}[{index}]", "must be a table")
        return value

    def parse_summary_acts(self) -> tuple[SummaryAct, ...]:
        acts: list[SummaryAct] = []
        for index, table in enumerate(self.tables("summary_acts")):
            where = f"summary act #{index + 1}"
            act = SummaryAct(
                id=self.require(table, "id", where, int),
                name=self.require(table, "name", where, str),
                description=str(table.get("description", "")),
            )
            acts.append(act)
        ids = [act.id for act in acts]
        if ids != list(range(1, len(acts) + 1)):
            raise self.fail("summary_acts", f"ids must be 1..{len(acts)} in order, got {ids}")
        self.check_unique([act.name for act in acts], "summary act")
        return tuple(acts)

    def parse_system_acts(self, summaries: Sequence[SummaryAct]) -> tuple[SystemAct, ...]:
        acts: list[SystemAct] = []
        for index, table in enumerate(self.tables("system_acts")):
            where = f"system act #{index + 1}"
            name = self.require(table, "name", where, str)
            where = f"system act {name!r}"
            summary = self.require(table, "summary", where, int)
            if not 1 <= summary <= len(summaries):
                raise self.fail(where, f"unknown summary act {summary}")
            shortcut = self.require(table, "shortcut", where, str)
            if len(shortcut) != 1:
                raise self.fail(where, f"shortcut must be a single key, got {shortcut!r}")
            supervised = table.get("supervised", "countdown")
            if supervised not in ("countdown", "confirm"):
                raise self.fail(
                    where, f"supervised must be 'countdown' or 'confirm', got {supervised!r}"
                )
            countdown = table.get("countdown_seconds")
            if countdown is not None and (
                isinstance(countdown, bool)
                or not isinstance(countdown, int | float)
                or not 0 < countdown <= 600
            ):
                raise self.fail(
                    where, f"countdown_seconds must be a number in (0, 600], got {countdown!r}"
                )
            acts.append(
                SystemAct(
                    name=name,
                    action_class=str(self.require(table, "action_class", where, str)),
                    summary=summary,
                    label=str(table.get("label", name)),
                    shortcut=shortcut,
                    description=str(table.get("description", "")),
                    supervised=str(supervised),
                    countdown_seconds=None if countdown is None else float(countdown),
                )
            )
        self.check_unique([act.name for act in acts], "system act")
        self.check_unique([act.shortcut for act in acts], "system act shortcut")
        unused = {s.id for s in summaries} - {act.summary for act in acts}
        if unused:
            raise self.fail("summary_acts", f"summary acts {sorted(unused)} have no dialog act")
        return tuple(acts)

    def parse_user_acts(
        self, system_act_names: set[str], variables: Mapping[str, Variable]
    ) -> tuple[UserAct, ...]:
        speech = {
            v.name: v
            for v in variables.values()
            if v.kind == "observation"
            and any(variables[p].kind == "user_action" for p in v.parents)
        }
        acts: list[UserAct] = []
        for index, table in enumerate(self.tables("user_acts")):
            name = self.require(table, "name", f"user act #{index + 1}", str)
            where = f"user act {name!r}"
            raw = table.get("observation", {})
            if not isinstance(raw, dict):
                raise self.fail(where, "observation must be a table of contexts")
            mapping: dict[str, dict[str, str]] = {}
            for context, values in raw.items():
                if context != "default" and context not in system_act_names:
                    raise self.fail(where, f"observation context {context!r} is an unknown act")
                if not isinstance(values, dict):
                    raise self.fail(where, f"observation for {context!r} must be a table")
                for variable, value in values.items():
                    if variable not in speech:
                        raise self.fail(
                            f"{where}, variable {variable!r}",
                            f"not a speech observation variable (known: {', '.join(speech)})",
                        )
                    if value not in speech[variable].states:
                        raise self.fail(
                            f"{where}, variable {variable!r}", f"unknown state {value!r}"
                        )
                mapping[context] = dict(values)
            acts.append(
                UserAct(
                    name=name, description=str(table.get("description", "")), observation=mapping
                )
            )
        self.check_unique([act.name for act in acts], "user act")
        return tuple(acts)

    def parse_panel(
        self, system_acts: Sequence[SystemAct], summaries: Sequence[SummaryAct]
    ) -> tuple[PanelGroup, ...]:
        act_shortcuts = {act.name: act.shortcut for act in system_acts}
        groups: list[PanelGroup] = []
        for index, table in enumerate(self.tables("panel")):
            title = self.require(table, "title", f"panel group #{index + 1}", str)
            where = f"panel group {title!r}"
            summary = table.get("summary")
            if summary is not None and not (
                isinstance(summary, int) and 1 <= summary <= len(summaries)
            ):
                raise self.fail(where, f"unknown summary act {summary!r}")
            buttons: list[PanelButton] = []
            for raw in self.require(table, "buttons", where, list):
                button_id = self.require(raw, "id", f"{where} button", str)
                bwhere = f"panel button {button_id!r}"
                act = self.require(raw, "act", bwhere, str)
                if act not in act_shortcuts:
                    raise self.fail(bwhere, f"unknown act {act!r}")
                shortcut = raw.get("shortcut")
                if shortcut is not None and (not isinstance(shortcut, str) or len(shortcut) != 1):
                    raise self.fail(bwhere, f"shortcut must be a single key, got {shortcut!r}")
                if (
                    shortcut is not None
                    and shortcut != act_shortcuts[act]
                    and (shortcut in act_shortcuts.values())
                ):
                    raise self.fail(bwhere, f"shortcut {shortcut!r} belongs to another act")
                buttons.append(
                    PanelButton(
                        id=button_id,
                        act=act,
                        text=self.require(raw, "text", bwhere, str),
                        shortcut=shortcut,
                    )
                )
            groups.append(PanelGroup(title=title, summary=summary, buttons=tuple(buttons)))
        all_buttons = [b for g in groups for b in g.buttons]
        self.check_unique([b.id for b in all_buttons], "panel button id")
        self.check_unique([b.shortcut for b in all_buttons if b.shortcut], "panel shortcut")
        missing = set(act_shortcuts) - {b.act for b in all_buttons}
        if missing:
            raise self.fail("panel", f"acts without a button: {sorted(missing)}")
        return tuple(groups)

    def check_unique(self, names: Sequence[str], what: str) -> None:
        seen: set[str] = set()
        for name in names:
            if name in seen:
                raise self.fail(what, f"{name!r} is declared twice")
            seen.add(name)

    # --- variables -------------------------------------------------------------------
    def parse_variables(self, summaries: Sequence[SummaryAct]) -> dict[str, Variable]:
        raw = self.data.get("variables")
        if not isinstance(raw, dict) or not raw:
            raise self.fail("domain", "needs a [variables.<name>] table per DBN variable")
        headers: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {}
        for name, table in raw.items():
            where = f"variable {name!r}"
            if not isinstance(table, dict):
                raise self.fail(where, "must be a table")
            kind = self.require(table, "kind", where, str)
            if kind not in VARIABLE_KINDS:
                raise self.fail(where, f"unknown kind {kind!r} (one of {VARIABLE_KINDS})")
            states = tuple(self.require(table, "states", where, list))
            if not states or not all(isinstance(s, str) for s in states):
                raise self.fail(where, "states must be a non-empty list of strings")
            if len(set(states)) != len(states):
                raise self.fail(where, f"duplicate states in {list(states)}")
            parents = tuple(self.require(table, "parents", where, list))
            headers[name] = (kind, states, parents)
        self.check_structure(headers, summaries)
        return {name: self.parse_variable(name, raw[name], headers) for name in raw}

    def check_structure(
        self,
        headers: Mapping[str, tuple[str, tuple[str, ...], tuple[str, ...]]],
        summaries: Sequence[SummaryAct],
    ) -> None:
        actions = [name for name, (kind, _, _) in headers.items() if kind == "action"]
        if len(actions) != 1:
            raise self.fail("variables", f"needs exactly one action variable, got {actions}")
        action_states = headers[actions[0]][1]
        if list(action_states) != [s.name for s in summaries]:
            raise self.fail(
                f"variable {actions[0]!r}",
                f"states must be the summary act names in id order {[s.name for s in summaries]}",
            )
        for name, (kind, _, parents) in headers.items():
            where = f"variable {name!r}"
            if kind == "action" and parents:
                raise self.fail(where, "the action variable has no parents")
            for parent in parents:
                target = parent.removeprefix(PREVIOUS_PREFIX)
                if target not in headers:
                    raise self.fail(where, f"missing parent {parent!r}: no such variable")
                parent_kind = headers[target][0]
                if parent.startswith(PREVIOUS_PREFIX) and parent_kind not in ("goal", "history"):
                    raise self.fail(
                        where,
                        f"parent {parent!r}: only goal and history variables are "
                        "carried to the next slice",
                    )
                if parent_kind == "observation":
                    raise self.fail(where, f"parent {parent!r}: observations have no children")
                if kind == "observation" and parent.startswith(PREVIOUS_PREFIX):
                    raise self.fail(where, f"parent {parent!r}: observe the current slice only")
            if len(set(parents)) != len(parents):
                raise self.fail(where, f"duplicate parents in {list(parents)}")
        self.check_acyclic(headers)

    def check_acyclic(
        self, headers: Mapping[str, tuple[str, tuple[str, ...], tuple[str, ...]]]
    ) -> None:
        # Within one slice only: edges from `prev.` variables cross slices forward.
        graph = {
            name: [p for p in parents if not p.startswith(PREVIOUS_PREFIX)]
            for name, (_, _, parents) in headers.items()
        }
        state: dict[str, int] = {}

        def visit(name: str, path: list[str]) -> None:
            if state.get(name) == 2:
                return
            if state.get(name) == 1:
                cycle = [*path[path.index(name) :], name]
                raise self.fail(f"variable {name!r}", f"cycle {' -> '.join(cycle)}")
            state[name] = 1
            for parent in graph[name]:
                visit(parent, [*path, name])
            state[name] = 2

        for name in graph:
            visit(name, [])

    def parent_states(
        self, parent: str, headers: Mapping[str, tuple[str, tuple[str, ...], tuple[str, ...]]]
    ) -> tuple[str, ...]:
        return headers[parent.removeprefix(PREVIOUS_PREFIX)][1]

    def parse_variable(
        self,
        name: str,
        table: Mapping[str, Any],
        headers: Mapping[str, tuple[str, tuple[str, ...], tuple[str, ...]]],
    ) -> Variable:
        kind, states, parents = headers[name]
        where = f"variable {name!r}"
        learnable = bool(table.get("learnable", False))
        if learnable and kind not in ("goal", "user_action"):
            raise self.fail(where, f"a {kind} variable cannot be learnable (it is clamped)")
        initial = None
        if kind in ("goal", "user_action", "history"):
            if "initial" not in table:
                raise self.fail(where, "missing 'initial' distribution")
            initial = self.distribution(table["initial"], states, f"{where}, initial")
        elif "initial" in table:
            raise self.fail(where, f"a {kind} variable has no 'initial' distribution")
        empty = table.get("empty")
        if empty is not None and empty not in states:
            raise self.fail(where, f"empty value {empty!r} is not a state")
        rule = table.get("rule")
        cpd: np.ndarray | None = None
        if kind == "action":
            pass
        elif rule is not None:
            cpd = self.rule_cpd(name, table, headers)
        else:
            if kind == "history":
                raise self.fail(where, f"a history variable needs a rule {HISTORY_RULES}")
            if "cpd" not in table or not isinstance(table["cpd"], dict):
                raise self.fail(where, "missing [variables.<name>.cpd] table")
            cpd = self.tabular_cpd(name, table["cpd"], states, parents, headers)
        return Variable(
            name=name,
            kind=kind,
            states=states,
            parents=parents,
            learnable=learnable,
            cpd=cpd,
            initial=initial,
            rule=rule,
            empty=empty,
        )

    def distribution(self, raw: Any, states: Sequence[str], where: str) -> np.ndarray:
        if not isinstance(raw, list) or len(raw) != len(states):
            raise self.fail(where, f"needs {len(states)} probabilities (one per state)")
        if not all(isinstance(p, int | float) and not isinstance(p, bool) for p in raw):
            raise self.fail(where, f"probabilities must be numbers, got {raw}")
        values = np.asarray(raw, dtype=float)
        if np.any(values < 0):
            raise self.fail(where, f"negative probability in {raw}")
        total = float(values.sum())
        if abs(total - 1.0) > ROW_SUM_TOLERANCE:
            raise self.fail(where, f"probabilities sum to {total:.6g}, not 1")
        return values / total

    def tabular_cpd(
        self,
        name: str,
        rows: Mapping[str, Any],
        states: Sequence[str],
        parents: Sequence[str],
        headers: Mapping[str, tuple[str, tuple[str, ...], tuple[str, ...]]],
    ) -> np.ndarray:
        where = f"variable {name!r}"
        parent_states = [self.parent_states(p, headers) for p in parents]
        patterns: list[tuple[tuple[str, ...], np.ndarray, str]] = []
        for key, raw in rows.items():
            parts = tuple(part.strip() for part in key.split(",")) if parents else ()
            if parents and len(parts) != len(parents):
                raise self.fail(
                    f"{where}, row {key!r}",
                    f"needs {len(parents)} parent values ({', '.join(parents)})",
                )
            if not parents and key.strip() not in ("", WILDCARD):
                raise self.fail(f"{where}, row {key!r}", "a root variable has one row '*'")
            for parent, part, known in zip(parents, parts, parent_states, strict=True):
                if part != WILDCARD and part not in known:
                    raise self.fail(
                        f"{where}, row {key!r}", f"unknown state {part!r} of parent {parent!r}"
                    )
            patterns.append((parts, self.distribution(raw, states, f"{where}, row {key!r}"), key))
        cpd = np.empty((*[len(s) for s in parent_states], len(states)))
        for combo in itertools.product(*parent_states):
            matches = [
                (sum(part != WILDCARD for part in parts), values, key)
                for parts, values, key in patterns
                if all(p in (WILDCARD, c) for p, c in zip(parts, combo, strict=True))
            ]
            if not matches:
                raise self.fail(where, f"no CPD row covers parents {', '.join(combo) or '()'}")
            best = max(m[0] for m in matches)
            winners = [m for m in matches if m[0] == best]
            if len(winners) > 1:
                keys = ", ".join(repr(m[2]) for m in winners)
                raise self.fail(where, f"rows {keys} both match {', '.join(combo)}; be specific")
            index = tuple(known.index(c) for known, c in zip(parent_states, combo, strict=True))
            cpd[index] = winners[0][1]
        return cpd

    def rule_cpd(
        self,
        name: str,
        table: Mapping[str, Any],
        headers: Mapping[str, tuple[str, tuple[str, ...], tuple[str, ...]]],
    ) -> np.ndarray:
        where = f"variable {name!r}"
        kind, states, parents = headers[name]
        rule = table["rule"]
        if rule not in HISTORY_RULES:
            raise self.fail(where, f"unknown rule {rule!r} (one of {HISTORY_RULES})")
        if kind != "history":
            raise self.fail(where, "only history variables are given by a rule")
        if "cpd" in table:
            raise self.fail(where, "a variable given by a rule has no cpd table")
        said = [p for p in parents if not p.startswith(PREVIOUS_PREFIX)]
        if parents != (said[0] if said else "", PREVIOUS_PREFIX + name) or len(said) != 1:
            raise self.fail(
                where, f"rule 'last_said' needs parents [<user action>, '{PREVIOUS_PREFIX}{name}']"
            )
        if headers[said[0]][0] != "user_action" or headers[said[0]][1] != states:
            raise self.fail(where, f"parent {said[0]!r} must be a user action with the same states")
        empty = table.get("empty")
        if empty not in states:
            raise self.fail(where, "rule 'last_said' needs 'empty', one of the states")
        size = len(states)
        cpd = np.zeros((size, size, size))
        empty_index = states.index(empty)
        for said_index, previous in itertools.product(range(size), range(size)):
            cpd[said_index, previous, previous if said_index == empty_index else said_index] = 1.0
        return cpd
