"""``gesturebot certs [--dir DIR] [--policy FILE] [--days N] [--force]``: the TLS material of the
secure profile. A certificate authority (``ca.pem``, ``ca.key``) and one certificate per
principal of the ACL policy plus the router (``<name>.pem``, ``<name>.key``, CN = the name, valid
for localhost and 127.0.0.1), made with the ``openssl`` command. Existing files are kept unless
``--force``; private keys are readable by their owner only. Never commit them: the default folder,
data/secure/tls, is ignored by git."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

DEFAULT_DIR = "data/secure/tls"
DEFAULT_POLICY = "data/secure/policy.yaml"


def register(sub) -> None:
    p = sub.add_parser("certs", help="make the secure profile's TLS certificates (a CA and one per service)")
    p.add_argument("--dir", default=DEFAULT_DIR, help=f"output folder (default {DEFAULT_DIR})")
    p.add_argument("--policy", default=DEFAULT_POLICY, help="ACL policy whose principals get certificates")
    p.add_argument("--days", type=int, default=365, help="validity of the certificates (days)")
    p.add_argument("--force", action="store_true", help="replace existing material (a new CA: every service's too)")
    p.set_defaults(func=run)


def openssl(folder: Path, *argv: str) -> None:
    done = subprocess.run(["openssl", *argv], cwd=folder, capture_output=True, text=True, timeout=60)
    if done.returncode:
        raise RuntimeError(f"openssl {argv[0]} failed: {done.stderr.strip()[-500:]}")


def make_ca(folder: Path, name: str = "ca", days: int = 365) -> None:
    """A self-signed certificate authority ``<name>.pem`` / ``<name>.key`` in ``folder``."""
    openssl(folder, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{name}.key", "-out",
            f"{name}.pem", "-days", str(days), "-subj", f"/CN=gesturebot-{name}")
    os.chmod(folder / f"{name}.key", 0o600)


def make_cert(folder: Path, common_name: str, out: str | None = None, ca: str = "ca", days: int = 365) -> None:
    """``<out>.pem`` / ``<out>.key`` (default out = common_name) signed by ``<ca>``, for localhost."""
    out = out or common_name
    openssl(folder, "req", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{out}.key", "-out", f"{out}.csr",
            "-subj", f"/CN={common_name}")
    (folder / f"{out}.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    openssl(folder, "x509", "-req", "-in", f"{out}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}.key",
            "-CAcreateserial", "-out", f"{out}.pem", "-days", str(days), "-extfile", f"{out}.ext")
    os.chmod(folder / f"{out}.key", 0o600)
    for tmp in (f"{out}.csr", f"{out}.ext"):
        (folder / tmp).unlink()


def principals(policy_file: str) -> list[str]:
    from runtime.config import load_struct, read_yaml, resolve_path
    from services.router.node import AclPolicy

    policy = load_struct(AclPolicy, read_yaml(resolve_path(policy_file)), f"ACL policy {policy_file}")
    return ["router", *sorted(policy.principals)]


def make_all(folder: Path, names: list[str], days: int = 365, force: bool = False) -> list[str]:
    """The CA and every name's certificate in ``folder``; returns what was made."""
    folder.mkdir(parents=True, exist_ok=True)
    made = []
    if force or not (folder / "ca.pem").exists():
        make_ca(folder, days=days)
        made.append("ca")
        force = True  # a new CA: every certificate must be signed by it
    for name in names:
        if force or not (folder / f"{name}.pem").exists():
            make_cert(folder, name, days=days)
            made.append(name)
    return made


def run(args) -> int:
    from runtime.config import PROJECT_ROOT

    if shutil.which("openssl") is None:
        print("gesturebot certs: needs the openssl command (Debian: apt-get install openssl)", file=sys.stderr)
        return 2
    folder = Path(args.dir)
    if not folder.is_absolute() and args.dir == DEFAULT_DIR:
        folder = PROJECT_ROOT / folder
    made = make_all(folder, principals(args.policy), days=args.days, force=args.force)
    print(f"{folder}: made {', '.join(made)}" if made else f"{folder}: every certificate already there (--force to remake)")
    return 0
