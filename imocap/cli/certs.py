"""``imocap certs``: a local CA and the router and client certificates it signs (development and tests only)."""

from __future__ import annotations

import typer

from imocap.cli.errors import CliError

certs_app = typer.Typer(
    help=(
        "Development certificates for TLS and mutual TLS: a local CA (init), then one certificate per site router "
        "or client (issue). Real deployments bring certificates of their own CA. See docs/security.md."
    ),
    no_args_is_help=True,
)


@certs_app.command("init")
def init(
    out: str = typer.Option(..., "--out", "-o", help="Folder for ca.pem and ca.key (created)."),
    name: str = typer.Option("imocap-dev-ca", "--name", help="Common name of the CA."),
    days: int = typer.Option(3650, "--days", help="Validity in days."),
    force: bool = typer.Option(False, "--force", help="Replace an existing CA (everything it issued stops working)."),
) -> None:
    """Create a local CA in OUT (ca.pem is handed to every member; ca.key stays private)."""
    from imocap.security.certs import CertError, init_ca

    try:
        made = init_ca(out, common_name=name, days=days, force=force)
    except CertError as e:
        raise CliError(str(e)) from None
    print(f"certs: CA {made.common_name!r} in {made.cert} (key {made.key})")


@certs_app.command("issue")
def issue(
    ca_dir: str = typer.Option(..., "--dir", "-d", help="The folder made by 'imocap certs init'."),
    site: list[str] = typer.Option(None, "--site", help="A site's router (repeatable); 'cloud' for the cloud's."),
    client: list[str] = typer.Option(None, "--client", help="A client, e.g. ingest-siteA, dash-siteA (repeatable)."),
    host: list[str] = typer.Option(
        None, "--host", help="Extra DNS name or IP of the router certificates (besides localhost, 127.0.0.1)."
    ),
    days: int = typer.Option(825, "--days", help="Validity in days."),
) -> None:
    """Issue router certificates (DIR/sites/SITE/router.pem, CN router-SITE) and client certificates
    (DIR/clients/NAME/client.pem, CN NAME: the identity access control matches)."""
    from imocap.security.certs import CertError, issue_client, issue_router

    if not site and not client:
        raise CliError("nothing to issue: give --site NAME and/or --client NAME")
    try:
        made = [issue_router(ca_dir, s, tuple(host or ()), days) for s in site or ()]
        made += [issue_client(ca_dir, c, days) for c in client or ()]
    except CertError as e:
        raise CliError(str(e)) from None
    for m in made:
        print(f"certs: {m.common_name!r} in {m.cert} (key {m.key})")


def register(app: typer.Typer) -> None:
    app.add_typer(certs_app, name="certs")
