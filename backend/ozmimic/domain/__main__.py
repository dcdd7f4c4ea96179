"""Check a domain file: ``python -m ozmimic.domain path/to/domain.toml`` (or a shipped name).

Prints a summary of the validated domain, or the validation error and exit status 1.
"""

from __future__ import annotations

import sys

from ozmimic.domain import DomainError, load_domain


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m ozmimic.domain <domain.toml | shipped name>", file=sys.stderr)
        return 2
    try:
        domain = load_domain(args[0])
    except DomainError as error:
        print(f"invalid domain: {error}", file=sys.stderr)
        return 1
    learnable = [name for name, v in domain.variables.items() if v.learnable]
    print(f"{domain.name}: valid ({domain.source})")
    print(
        f"  {len(domain.system_acts)} system acts in {len(domain.summary_acts)} summary acts, "
        f"{len(domain.user_acts)} user acts"
    )
    print(f"  variables: {', '.join(domain.variables)}")
    print(f"  learnable: {', '.join(learnable) or '-'}")
    print(
        f"  panel: {sum(len(g.buttons) for g in domain.panel)} buttons "
        f"in {len(domain.panel)} groups"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
