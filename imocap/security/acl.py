"""From one readable rules file (sites, users and their roles) to the routers' and clients' configurations.

Rules file (json5; ``imocap acl --rules sites.json5 --out DIR``)::

    {
      certs: "certs",            // the 'imocap certs' folder, relative to this file (or absolute: as on the machines)
      cloud: { listen: "tls/0.0.0.0:7448", endpoint: "tls/cloud.example.org:7448" },   // optional
      sites: {
        siteA: { listen: "tls/0.0.0.0:7448", endpoint: "tls/edge-a.local:7448",
                 uplink: ["mocap/siteA/**"] },   // what crosses the link to the cloud (default: the whole site)
      },
      users: {
        "ingest-siteA": { role: "ingest", site: "siteA" },        // router: its site's (default)
        "dash-siteA":   { role: "dashboard", site: "siteA", router: "cloud" },
        "store":        { role: "store" },                         // every site; router: the cloud's if any
      },
    }

Roles (``ROLES``): ``ingest`` publishes ``mocap/<site>/**/raw`` only; ``pipeline`` (fusion, anatomy, pose)
reads and writes ``mocap/<site>/**``; ``dashboard`` subscribes ``mocap/<site>/**`` and queries its history;
``store`` subscribes its sites and is the only one that may answer ``mocap/*/*/history/**``. A dashboard with
``calibrate: true`` may also query ``mocap/<site>/*/anatomy/calibrate`` (drive the guided calibration). Every role
may publish its status and liveliness token (``imocap/**``). Anything not allowed is denied.

Output: ``DIR/router-<name>.json5`` per router (``imocap router --config``) and ``DIR/clients/<user>.json5`` per
user (the service's ``--config``: its ``bus`` section). Every member is known by the common name of its
certificate (mutual TLS on every link; a router's is ``router-<name>``), so each needs one from ``imocap certs``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from imocap.security.certs import ROUTER_PREFIX, check_name, router_common_name

ALL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
CLOUD = "cloud"
ADV = "/@adv/**"  # zenoh-ext's advanced publisher/subscriber (lossless) use verbatim @adv chunks: ** skips them
SPACE = ("mocap/**", "mocap/**" + ADV)  # the data space: declarations in it carry no data
SPACE_ADV = "mocap/**" + ADV


class RulesError(ValueError):
    """The rules file is wrong; the message says where and what to write instead."""


@dataclass(frozen=True)
class Grant:
    """Messages allowed in one direction on key expressions; ``flow`` as the router sees it (ingress: from the
    member, egress: to it)."""

    flow: str
    messages: tuple[str, ...]
    key_exprs: tuple[str, ...]


def publish(*kes: str) -> list[Grant]:
    """Put on ``kes``. The member also sees every subscription in the data space: a zenoh client sends only what
    some subscriber declared, so a store's ``mocap/**`` must reach an ingest of ``mocap/<site>/**/raw``. With the
    lossless machinery: its @adv queryable, token and heartbeats, and its replies to history and recovery queries
    on the samples' own keys."""
    return [
        Grant("ingress", ("put", "delete", "reply"), kes),
        Grant("egress", ("declare_subscriber",), SPACE),
        Grant("egress", ("query",), (SPACE_ADV,)),
        *[Grant(flow, ALL_MESSAGES, _adv(kes)) for flow in ("ingress", "egress")],
    ]


def subscribe(*kes: str, space: tuple[str, ...] = SPACE) -> list[Grant]:
    """Receive what is published on ``kes``. Subscriptions may be declared anywhere in ``space`` (the store's
    is ``mocap/**``; a declaration wider than the allowed keys would be denied whole, bus-notes §6): what is
    delivered is filtered message by message, on egress. Lossless history and recovery included."""
    return [
        Grant("ingress", ("declare_subscriber",), space),
        Grant(
            "ingress", ("query", "declare_liveliness_subscriber", "liveliness_query", "liveliness_token"), (SPACE_ADV,)
        ),
        Grant("egress", ("put", "delete", "reply"), kes),
        Grant("egress", ("put", "reply", "liveliness_token"), _adv(kes)),
    ]


def ask(*kes: str) -> list[Grant]:
    """Query ``kes`` and get the replies (kept narrow: a query can be a command, e.g. anatomy's calibrate)."""
    return [Grant("ingress", ("query",), kes), Grant("egress", ("reply",), kes)]


def answer(*kes: str, declared: tuple[str, ...] = ()) -> list[Grant]:
    """Serve queries on ``kes``; the queryable may be declared on ``declared`` too (the store's spans sites)."""
    return [
        Grant("ingress", ("declare_queryable",), kes + declared),
        Grant("ingress", ("reply",), kes),
        Grant("egress", ("query",), kes),
    ]


def _adv(kes) -> tuple[str, ...]:
    return tuple(k + ADV for k in kes)


def service_health() -> list[Grant]:
    """A service's status messages and liveliness token (imocap/status/**, imocap/alive/**)."""
    return [Grant("ingress", ("put", "liveliness_token"), ("imocap/status/**", "imocap/alive/**"))]


def watch_health() -> list[Grant]:
    """See the services' status and liveliness (imocap health, a dashboard)."""
    return subscribe("imocap/status/**", space=("imocap/status/**",)) + [
        Grant("ingress", ("declare_liveliness_subscriber", "liveliness_query"), ("imocap/alive/**",)),
        Grant("egress", ("liveliness_token",), ("imocap/alive/**",)),
    ]


def history_keys(site: str) -> tuple[str, ...]:
    return (f"mocap/{site}/*/history", f"mocap/{site}/*/history/**")


def role_ingest(sites: list[str]) -> list[Grant]:
    return [g for s in sites for g in publish(f"mocap/{s}/**/raw")] + service_health()


def role_pipeline(sites: list[str]) -> list[Grant]:
    kes = tuple(f"mocap/{s}/**" for s in sites)
    calibrate = tuple(f"mocap/{s}/*/anatomy/**" for s in sites)
    return subscribe(*kes) + publish(*kes) + ask(*kes) + answer(*calibrate) + service_health()


def role_dashboard(sites: list[str], calibrate: bool = False) -> list[Grant]:
    """``calibrate``: the dashboard may also drive anatomy's guided calibration of its sites' subjects."""
    history = tuple(k for s in sites for k in history_keys(s))
    calibration = ask(*(f"mocap/{s}/*/anatomy/calibrate" for s in sites)) if calibrate else []
    return (
        subscribe(*(f"mocap/{s}/**" for s in sites)) + ask(*history) + calibration + watch_health() + service_health()
    )


def role_store(sites: list[str]) -> list[Grant]:
    history = tuple(k for s in sites for k in history_keys(s))
    every = ("mocap/*/*/history", "mocap/*/*/history/**")  # what the store declares (services/store/config.py)
    return subscribe(*(f"mocap/{s}/**" for s in sites)) + answer(*history, declared=every) + service_health()


ROLES = {"ingest": role_ingest, "pipeline": role_pipeline, "dashboard": role_dashboard, "store": role_store}


@dataclass
class Router:
    """One router of the deployment: a site's or the cloud's."""

    name: str
    listen: tuple[str, ...]
    endpoint: str
    uplink: tuple[str, ...] = ()  # key expressions that cross to the cloud (sites only)
    members: dict[str, list[Grant]] = field(default_factory=dict)  # identity -> grants


@dataclass
class Rules:
    certs: Path
    routers: dict[str, Router]
    users: dict[str, tuple[str, list[str], str, bool]]  # name -> (role, sites, router, calibrate)


def parse(doc: dict, base: Path) -> Rules:
    """Check a rules document (``base``: the folder relative paths start from)."""
    _known(doc, {"certs", "cloud", "sites", "users"}, "the rules file")
    sites = doc.get("sites") or {}
    if not isinstance(sites, dict) or not sites:
        raise RulesError('sites is missing or empty; e.g. sites: {siteA: {listen: "tls/0.0.0.0:7448"}}')
    routers = {name: _router(name, spec, f"sites.{name}") for name, spec in sites.items()}
    if CLOUD in routers:
        raise RulesError(f"a site may not be named {CLOUD!r} (kept for the cloud router)")
    if doc.get("cloud") is not None:
        routers[CLOUD] = _router(CLOUD, doc["cloud"], "cloud")
    users = {name: _user(name, spec, list(sites), routers) for name, spec in (doc.get("users") or {}).items()}
    return Rules((base / doc.get("certs", "certs")).resolve(), routers, users)


def _known(spec, keys: set[str], where: str) -> None:
    if not isinstance(spec, dict):
        raise RulesError(f"{where} must be an object {{...}}")
    unknown = set(spec) - keys
    if unknown:
        raise RulesError(f"{where} has unknown setting(s) {sorted(unknown)}; known: {', '.join(sorted(keys))}")


def _router(name: str, spec, where: str) -> Router:
    _known(spec, {"listen", "endpoint", "uplink"}, where)
    check_name(name, "site")
    listen = spec.get("listen") or "tls/0.0.0.0:7448"
    listen = (listen,) if isinstance(listen, str) else tuple(listen)
    if not all(ep.startswith("tls/") for ep in listen):
        raise RulesError(f"{where}.listen {list(listen)}: a secured router listens on tls/ endpoints only")
    endpoint = spec.get("endpoint") or listen[0].replace("0.0.0.0", "127.0.0.1")
    uplink = spec.get("uplink") or ([f"mocap/{name}/**"] if name != CLOUD else [])
    return Router(name, listen, endpoint, tuple([uplink] if isinstance(uplink, str) else uplink))


def _user(name: str, spec, sites: list[str], routers: dict[str, Router]):
    where = f"users.{name}"
    _known(spec, {"role", "site", "sites", "router", "calibrate"}, where)
    check_name(name, "user")
    role = spec.get("role")
    if role not in ROLES:
        raise RulesError(f"{where}.role is {role!r}; use one of {', '.join(ROLES)}")
    own = spec.get("sites") or ([spec["site"]] if spec.get("site") else (sites if role == "store" else []))
    if not own:
        raise RulesError(f"{where}: give its site (site: NAME); only the store defaults to every site")
    for s in own:
        if s not in sites:
            raise RulesError(f"{where}: site {s!r} is not in sites ({', '.join(sites)})")
    default = CLOUD if CLOUD in routers and (role == "store" or len(own) > 1) else own[0]
    router = spec.get("router", default)
    if router not in routers:
        raise RulesError(f"{where}.router {router!r} is not a router here ({', '.join(routers)})")
    calibrate = bool(spec.get("calibrate", False))
    if calibrate and role != "dashboard":
        raise RulesError(f"{where}: calibrate is a dashboard's setting (role {role!r} has no such choice)")
    return role, list(own), router, calibrate


def generate(rules: Rules, out: Path) -> list[Path]:
    """Write every router's and client's configuration under ``out``; the paths written."""
    members: dict[str, dict[str, list[Grant]]] = {r: {} for r in rules.routers}
    for user, (role, sites, router, calibrate) in rules.users.items():
        members[router][user] = role_dashboard(sites, calibrate) if role == "dashboard" else ROLES[role](sites)
    links = _links(rules)
    for (here, there), kes in links.items():
        members[here][router_common_name(there)] = _link_grants(kes)
    written = []
    for name, router in rules.routers.items():
        written.append(_write_router(rules, router, members[name], out))
    for user, (_, _, router, _) in rules.users.items():
        written.append(_write_client(rules, user, rules.routers[router], out))
    return written


def _links(rules: Rules) -> dict[tuple[str, str], tuple[str, ...]]:
    """(router, peer router) -> key expressions allowed across: each site's uplink, on both ends."""
    if CLOUD not in rules.routers:
        return {}
    out = {}
    for name, r in rules.routers.items():
        if name != CLOUD:
            kes = r.uplink + ("imocap/status/**", "imocap/alive/**")
            out[(name, CLOUD)] = out[(CLOUD, name)] = kes
    return out


def _link_grants(kes: tuple[str, ...]) -> list[Grant]:
    """A router link: every message on the uplink's keys, declarations and lossless queries anywhere in the
    data space (so that a cloud store's ``mocap/**`` reaches the site's publishers)."""
    data = kes + _adv(k for k in kes if k.startswith("mocap/"))
    declarations = ("declare_subscriber", "declare_queryable", "declare_liveliness_subscriber", "liveliness_query")
    grants = [Grant(flow, ALL_MESSAGES, data) for flow in ("ingress", "egress")]
    grants += [Grant(flow, declarations, SPACE) for flow in ("ingress", "egress")]
    return grants + [Grant(flow, ("query",), (SPACE_ADV,)) for flow in ("ingress", "egress")]


def access_control(members: dict[str, list[Grant]], store_ids: set[str]) -> dict:
    """The zenoh ``access_control`` section: default deny, one subject and policy per member, and a deny of
    history answers for every end member but the store (deny wins over allow)."""
    rules, subjects, policies = [], [], []
    for ident, grants in sorted(members.items()):
        ids = []
        for j, g in enumerate(grants):
            rid = f"{ident}.{j}"
            ids.append(rid)
            rules.append(
                {
                    "id": rid,
                    "permission": "allow",
                    "flows": [g.flow],
                    "messages": list(g.messages),
                    "key_exprs": list(g.key_exprs),
                }
            )
        subjects.append({"id": ident, "cert_common_names": [ident]})
        policies.append({"id": ident, "rules": ids, "subjects": [ident]})
    deny_to = [ident for ident in sorted(members) if ident not in store_ids and not ident.startswith(ROUTER_PREFIX)]
    if deny_to:
        rules.append(
            {
                "id": "only_store_answers_history",
                "permission": "deny",
                "flows": ["ingress"],  # what a member sends; replies to a dashboard (egress) still pass
                "messages": ["declare_queryable", "reply"],
                "key_exprs": ["mocap/*/*/history", "mocap/*/*/history/**"],
            }
        )
        policies.append({"id": "no_history_answers", "rules": ["only_store_answers_history"], "subjects": deny_to})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def _tls(rules: Rules, cert_stem: str) -> dict[str, str]:
    return {
        "ca": str(rules.certs / "ca.pem"),
        "cert": str(rules.certs / f"{cert_stem}.pem"),
        "key": str(rules.certs / f"{cert_stem}.key"),
    }


def _write_router(rules: Rules, router: Router, members, out: Path) -> Path:
    stores = {u for u, (role, *_) in rules.users.items() if role == "store"}
    bus = {"mode": "router", "listen": list(router.listen), "tls": _tls(rules, f"sites/{router.name}/router")}
    if router.name != CLOUD and CLOUD in rules.routers:
        bus["connect"] = [rules.routers[CLOUD].endpoint]
    bus["zenoh"] = {"access_control": access_control(members, stores)}
    path = out / f"router-{router.name}.json5"
    _write_doc(path, f"imocap router --config {path.name}   (generated by imocap acl; edit the rules, not this)", bus)
    return path


def _write_client(rules: Rules, user: str, router: Router, out: Path) -> Path:
    bus = {"connect": [router.endpoint], "tls": _tls(rules, f"clients/{user}/client")}
    path = out / "clients" / f"{user}.json5"
    role, sites, *_ = rules.users[user]
    _write_doc(path, f"{user}: {role} of {', '.join(sites)} via router {router.name} (generated by imocap acl)", bus)
    return path


def _write_doc(path: Path, comment: str, bus: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"// {comment}\n" + json.dumps({"bus": bus}, indent=2) + "\n")


def missing_certificates(rules: Rules) -> list[str]:
    """The 'imocap certs issue' arguments still needed for these rules (empty: all there)."""
    need = []
    if not (rules.certs / "ca.pem").is_file():
        need.append(f"imocap certs init --out {rules.certs}")
    for name in rules.routers:
        if not (rules.certs / f"sites/{name}/router.pem").is_file():
            need.append(f"--site {name}")
    need += [f"--client {u}" for u in rules.users if not (rules.certs / f"clients/{u}/client.pem").is_file()]
    return need
