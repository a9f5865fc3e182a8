"""bus.tls: file, then IMOCAP_TLS_*, then flags; the zenoh settings a client and a router get from it."""

import pytest

from imocap.bus.config import BusConfig, ConfigError, bus_config, router_defaults
from imocap.bus.session import BusError, open_session
from imocap.security.tls import TlsFiles


def test_file_then_environment_then_flags():
    doc = {"bus": {"tls": {"ca": "f-ca.pem", "cert": "f.pem", "key": "f.key"}}}
    assert bus_config(doc, {}).tls == TlsFiles("f-ca.pem", "f.pem", "f.key")
    env = {"IMOCAP_TLS_CA": "e-ca.pem"}
    assert bus_config(doc, env).tls == TlsFiles("e-ca.pem", "f.pem", "f.key")
    flags = {"ca": None, "cert": "x.pem", "key": "x.key"}
    assert bus_config(doc, env, tls=flags).tls == TlsFiles("e-ca.pem", "x.pem", "x.key")
    assert bus_config({}, {}).tls is None


def test_mutual_tls_settings_for_client_and_router():
    files = TlsFiles("ca.pem", "me.pem", "me.key")
    client = files.zenoh_settings("client")
    assert client["transport/link/tls/enable_mtls"] is True  # without it a client never sends its certificate
    assert client["transport/link/tls/connect_certificate"] == "me.pem"
    assert "transport/link/tls/listen_certificate" not in client
    router = files.zenoh_settings("router")
    assert router["transport/link/tls/listen_private_key"] == "me.key"
    assert router["transport/link/tls/root_ca_certificate"] == "ca.pem"
    assert "transport/link/tls/enable_mtls" not in TlsFiles("ca.pem").zenoh_settings("client")  # TLS only
    BusConfig(tls=files).to_zenoh()  # zenoh takes every key
    bus_config({}, {}, mode="router", defaults=router_defaults(), tls={"cert": "a", "key": "b"}).to_zenoh()


def test_bad_tls_settings_say_what_to_write(tmp_path):
    with pytest.raises(ConfigError, match="both a certificate and its private key"):
        bus_config({"bus": {"tls": {"cert": "a.pem"}}}, {})
    with pytest.raises(ConfigError, match="unknown setting"):
        bus_config({"bus": {"tls": {"certificate": "a.pem"}}}, {})
    with pytest.raises(ConfigError, match="must be an object"):
        bus_config({"bus": {"tls": "a.pem"}}, {})
    missing = BusConfig(tls=TlsFiles(str(tmp_path / "ca.pem")), open_timeout_s=1.0)
    with pytest.raises(BusError, match="imocap certs"):
        open_session(missing)
