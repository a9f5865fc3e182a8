"""``imocap acl``: the routers' access control and every member's bus settings, from one rules file."""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError


def acl(
    rules: str = typer.Option(..., "--rules", "-r", help="The rules file (json5): sites, users and their roles."),
    out: str = typer.Option(..., "--out", "-o", help="Folder for router-<name>.json5 and clients/<user>.json5."),
) -> None:
    """Generate each router's configuration (mutual TLS, default-deny access control) and each client's
    'bus' section from RULES. Roles: ingest (publishes mocap/<site>/**/raw only), pipeline (fusion, anatomy,
    pose of a site), dashboard (subscribes mocap/<site>/** and queries its history), store (the only one that
    answers history queries). The rules file's format is in docs/security.md."""
    from imocap.bus.config import ConfigError, read_file
    from imocap.security.acl import RulesError, generate, missing_certificates, parse
    from imocap.security.certs import CertError

    if not Path(rules).is_file():
        raise CliError(f"no rules file at {rules}; start from deploy/sites.example.json5 (docs/security.md)")
    try:
        parsed = parse(read_file(rules), Path(rules).resolve().parent)
        written = generate(parsed, Path(out))
    except (ConfigError, RulesError, CertError) as e:
        raise CliError(f"{rules}: {e}") from None
    for p in written:
        print(f"acl: wrote {p}")
    need = missing_certificates(parsed)
    if need:
        issue = [n for n in need if n.startswith("--")]
        print(f"acl: certificates still to make in {parsed.certs}:")
        for n in need:
            if not n.startswith("--"):
                print(f"  {n}")
        if issue:
            print(f"  imocap certs issue --dir {parsed.certs} {' '.join(issue)}")


def register(app: typer.Typer) -> None:
    app.command("acl")(acl)
