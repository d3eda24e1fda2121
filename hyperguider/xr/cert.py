"""`hyperguider cert`: a self-signed TLS pair for the XR client on the LAN.

A headset's browser grants WebXR only to secure contexts: https, or localhost. For a LAN
address the operator needs a certificate; this one names the machine's LAN address (and any
extra names), so the headset can be told to trust it once (docs/xr.md).
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import ssl
from pathlib import Path

from ..access import lan_address as lan_address
from ..errors import HyperGuiderError


def server_tls(cert: str | os.PathLike, key: str | os.PathLike) -> ssl.SSLContext:
    """A server-side TLS context from a PEM certificate and key (the XR bridge's and the
    desktop token gate's); HyperGuiderError naming the files when they cannot be loaded."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    try:
        ctx.load_cert_chain(str(cert), str(key))
    except (OSError, ssl.SSLError) as exc:
        raise HyperGuiderError(f"cannot load TLS cert {cert} / key {key}: {exc}") from exc
    return ctx


def make_self_signed(
    out_dir: Path, hosts: list[str] | None = None, *, days: int = 365
) -> tuple[Path, Path, list[str]]:
    """Write cert.pem and key.pem (EC P-256) into out_dir; returns (cert, key, names)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    if not 1 <= int(days) <= 3650:
        raise HyperGuiderError(f"--days must be 1..3650, got {days}")
    names = [lan_address(), "localhost", "127.0.0.1", *(hosts or [])]
    names = list(dict.fromkeys(names))
    alt = []
    for n in names:
        try:
            alt.append(x509.IPAddress(ipaddress.ip_address(n)))
        except ValueError:
            alt.append(x509.DNSName(n))
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"HyperGuider {names[0]}")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=int(days)))
        .add_extension(x509.SubjectAlternativeName(alt), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage([x509.oid.ExtendedKeyUsageOID.SERVER_AUTH]), critical=False
        )
        .sign(key, hashes.SHA256())
    )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cert_path, key_path = out / "cert.pem", out / "key.pem"
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(
            key.private_bytes(
                serialization.Encoding.PEM,
                serialization.PrivateFormat.PKCS8,
                serialization.NoEncryption(),
            )
        )
    return cert_path, key_path, names
