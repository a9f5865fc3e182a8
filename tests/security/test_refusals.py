"""The router's refusal log: zenoh's own lines (as zenoh 1.10.2 writes them) become one clear line each; a
permission evaluation while caching is not reported as an attempt."""

import logging

from imocap.security.refusals import RefusalLog

ZID = "198a9a3df4a4530ee4a9cfd7ad0653ce"
WHO = f"{ZID} on Interface(lo)+CertCommonName(dash-A)+Transport(Tls)+{ZID}"
T = "\x1b[35mTRACE\x1b[0m  rx-0 ThreadId(08) \x1b[2mzenoh::net::routing::interceptor::access_control\x1b[0m: "


def _run(lines, caplog, capsys):
    log = RefusalLog()
    with caplog.at_level(logging.WARNING, logger="imocap.router"):
        for line in lines:
            log.handle(line)
    return [r.getMessage() for r in caplog.records], capsys.readouterr().out


def test_denials_are_reworded_and_evaluations_are_not(caplog, capsys):
    lines = [
        T + "ACL (ingress): caching permissions for `mocap/siteA/p/x` ...",
        T + f"{WHO} is unauthorized to Reply (ingress) on mocap/siteA/p/x",  # evaluation only
        T + f"{WHO} is authorized to Put (ingress) on mocap/siteA/p/x",
        T + f"{WHO} is unauthorized to Put (ingress) on mocap/siteB/x",  # a real attempt
        T + f"Using cached result: {ZID} is unauthorized to Put (ingress) on mocap/siteB/y",
        T + f"Using cached result: {ZID} is unauthorized to Put (ingress) on mocap/siteB/y",
        T + f"Using cached result: {ZID} is unauthorized to Put (ingress) on mocap/siteB/y",
        "2026 INFO acc-0 zenoh::net::routing::interceptor::access_control: abc123 did not match any configured ACL "
        "subject. Default permission `Deny` will be applied on all messages",
        "2026 WARN acc-0 ThreadId(06) zenoh_link_tls::unicast: received fatal alert: UnknownCA. Hint: increase the "
        "system open file limit.",
        "2026 WARN something else entirely",
    ]
    warnings, passed = _run(lines, caplog, capsys)
    assert warnings[0].startswith("router: ACCESS DENIED: certificate CN dash-A may not send put on mocap/siteB/x")
    assert "certificate CN dash-A may not send put on mocap/siteB/y" in warnings[1] and "1 time" in warnings[1]
    assert "2 times" in warnings[2]  # the third is not repeated (1st, 2nd, 4th, ...)
    assert "zenoh id abc123 matches no access-control subject" in warnings[3].replace(")", "")
    assert warnings[4].startswith("router: TLS REFUSED") and "UnknownCA" in warnings[4]
    assert len(warnings) == 5
    assert not any("reply" in w for w in warnings)
    assert passed == "2026 WARN something else entirely\n"
