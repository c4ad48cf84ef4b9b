"""Helpers of the deployment tests: throwaway TLS certificates, the deploy/ folder, a `teleassist router` process."""

from __future__ import annotations

import datetime
import ipaddress
import os
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
REPO = DEPLOY.parent


@dataclass(frozen=True)
class Certs:
    dir: Path
    ca: Path
    router_cert: Path
    router_key: Path
    rogue_ca: Path
    """A CA that signed nothing the router trusts."""


def make_certs(d: Path) -> Certs:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)

    def name(cn: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    def cert(
        cn: str, key: ec.EllipticCurvePrivateKey, issuer: str, issuer_key: ec.EllipticCurvePrivateKey, *, ca: bool
    ) -> x509.Certificate:
        b = (
            x509.CertificateBuilder()
            .subject_name(name(cn))
            .issuer_name(name(issuer))
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True)
        )
        if not ca:
            b = b.add_extension(
                x509.SubjectAlternativeName([x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]), critical=False
            )
        return b.sign(issuer_key, hashes.SHA256())

    def write(path: Path, data: bytes, mode: int = 0o644) -> Path:
        path.write_bytes(data)
        path.chmod(mode)
        return path

    pem = serialization.Encoding.PEM
    d.mkdir(parents=True, exist_ok=True)
    ca_key, rogue_key, router_key = (ec.generate_private_key(ec.SECP256R1()) for _ in range(3))
    ca = cert("teleassist test lab CA", ca_key, "teleassist test lab CA", ca_key, ca=True)
    rogue = cert("someone else's CA", rogue_key, "someone else's CA", rogue_key, ca=True)
    router = cert("wheelchair-01", router_key, "teleassist test lab CA", ca_key, ca=False)
    key_bytes = router_key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    return Certs(
        d,
        write(d / "ca.pem", ca.public_bytes(pem)),
        write(d / "router.pem", router.public_bytes(pem)),
        write(d / "router.key", key_bytes, 0o600),
        write(d / "rogue-ca.pem", rogue.public_bytes(pem)),
    )


class RouterProcess:
    """`teleassist router` in a child process, started and ready (its 'router up' log line seen)."""

    def __init__(self, argv: list[str], *, env: dict[str, str] | None = None, ready_timeout_s: float = 20.0) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "teleassist", "router", *argv],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, **(env or {})},
        )
        self.lines: list[str] = []
        ready = threading.Event()

        def read() -> None:
            assert self.proc.stderr is not None
            for line in self.proc.stderr:
                self.lines.append(line)
                if 'msg="router up"' in line:
                    ready.set()
            ready.set()

        threading.Thread(target=read, daemon=True).start()
        if not ready.wait(ready_timeout_s) or self.proc.poll() is not None:
            self.stop()
            raise AssertionError("teleassist router did not start:\n" + "".join(self.lines))

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode
