"""imocap certs: a CA and the router/client certificates it signs, as zenoh's rustls needs them."""

import pytest

from imocap.cli.main import main
from imocap.security import certs


def _load(path):
    from cryptography import x509

    return x509.load_pem_x509_certificate(path.read_bytes())


def test_issued_certificates_chain_to_the_ca_with_names_and_usages(tmp_path):
    from cryptography import x509
    from cryptography.x509.oid import ExtendedKeyUsageOID

    assert main(["certs", "init", "--out", str(tmp_path)]) == 0
    assert main(["certs", "issue", "-d", str(tmp_path), "--site", "siteA", "--host", "edge-a.local"]) == 0
    assert main(["certs", "issue", "-d", str(tmp_path), "--client", "dash-siteA"]) == 0
    ca = _load(tmp_path / "ca.pem")
    router = _load(tmp_path / "sites/siteA/router.pem")
    client = _load(tmp_path / "clients/dash-siteA/client.pem")
    for leaf in (router, client):
        leaf.verify_directly_issued_by(ca)
        assert not leaf.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert certs.common_name(tmp_path / "sites/siteA/router.pem") == "router-siteA"
    assert certs.common_name(tmp_path / "clients/dash-siteA/client.pem") == "dash-siteA"
    san = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert {"localhost", "edge-a.local"} <= set(san.get_values_for_type(x509.DNSName))
    assert [str(ip) for ip in san.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    eku = router.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH} <= set(eku)
    assert (tmp_path / "clients/dash-siteA/client.key").read_text().startswith("-----BEGIN PRIVATE KEY-----")
    assert (tmp_path / "ca.key").stat().st_mode & 0o077 == 0


def test_refusals_say_what_to_do(tmp_path, capsys):
    assert main(["certs", "issue", "-d", str(tmp_path), "--client", "a"]) == 2
    assert "imocap certs init --out" in capsys.readouterr().err
    certs.init_ca(tmp_path)
    with pytest.raises(certs.CertError, match="--force"):
        certs.init_ca(tmp_path)
    for bad in ("router-x", "a/b", ""):
        with pytest.raises(certs.CertError):
            certs.issue_client(tmp_path, bad)
