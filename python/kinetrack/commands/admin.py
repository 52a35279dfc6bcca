"""`kinetrack admin`: set up and manage the service's data directory without a running server.

kinetrack admin init --data DIR --username admin          # first admin (password prompted or --password-file)
kinetrack admin user add --data DIR NAME --role clinician
kinetrack admin user list --data DIR
kinetrack admin patient add --data DIR --id p1 --name "Ann Example" --tz Europe/Berlin [--clinician NAME]
kinetrack admin patient list --data DIR
kinetrack admin device add --data DIR --patient p1 [--id d1]   # prints the device token once
kinetrack admin device revoke --data DIR d1
kinetrack admin audit verify --data DIR
"""

from __future__ import annotations

import argparse
import getpass
import json
import secrets
import sys
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "admin",
        help="manage users, patients and devices of a `kinetrack serve` data directory",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    asub = p.add_subparsers(dest="admin_command", metavar="WHAT", required=True)

    def common(q):
        q.add_argument("--data", required=True, type=Path, metavar="DIR")
        q.add_argument("--database", default=None, metavar="URL")

    q = asub.add_parser("init", help="create the data directory and the first admin")
    common(q)
    q.add_argument("--username", default="admin")
    q.add_argument("--password-file", type=Path, default=None, help="read the password from this file (else prompt)")
    q.set_defaults(func=_init)

    u = asub.add_parser("user", help="users").add_subparsers(dest="op", required=True)
    q = u.add_parser("add")
    common(q)
    q.add_argument("username")
    q.add_argument("--role", choices=("admin", "clinician", "viewer"), default="clinician")
    q.add_argument("--display-name", default="")
    q.add_argument("--password-file", type=Path, default=None)
    q.set_defaults(func=_user_add)
    q = u.add_parser("list")
    common(q)
    q.set_defaults(func=_user_list)

    pt = asub.add_parser("patient", help="patients").add_subparsers(dest="op", required=True)
    q = pt.add_parser("add")
    common(q)
    q.add_argument("--id", default=None)
    q.add_argument("--name", required=True)
    q.add_argument("--tz", default="UTC")
    q.add_argument("--placement", default="lower_back")
    q.add_argument("--profile", default="thesis-nelson2005")
    q.add_argument("--clinician", action="append", default=[], help="assign to this user (repeatable)")
    q.set_defaults(func=_patient_add)
    q = pt.add_parser("list")
    common(q)
    q.set_defaults(func=_patient_list)

    d = asub.add_parser("device", help="devices").add_subparsers(dest="op", required=True)
    q = d.add_parser("add")
    common(q)
    q.add_argument("--patient", required=True)
    q.add_argument("--id", default=None)
    q.add_argument("--label", default="")
    q.set_defaults(func=_device_add)
    q = d.add_parser("revoke")
    common(q)
    q.add_argument("device_id")
    q.set_defaults(func=_device_revoke)

    a = asub.add_parser("audit", help="audit log").add_subparsers(dest="op", required=True)
    q = a.add_parser("verify")
    common(q)
    q.set_defaults(func=_audit_verify)


def _storage(args):
    from ..serve.config import ServeConfig
    from ..serve.storage import open_storage

    cfg = ServeConfig(args.data, args.database)
    cfg.data_dir.mkdir(parents=True, exist_ok=True)
    return open_storage(cfg.db_url)


def _password(path: Path | None) -> str:
    from ..errors import KinetrackError

    pw = path.read_text().strip() if path is not None else getpass.getpass("password: ")
    if len(pw) < 8:
        raise KinetrackError("the password must have at least 8 characters")
    return pw


def _check_id(value: str, what: str) -> str:
    from ..errors import KinetrackError
    from ..serve.routes.deps import ID_RE

    if not ID_RE.match(value):
        raise KinetrackError(f"{what} {value!r}: use 1-64 of A-Z a-z 0-9 . _ - (starting with a letter or digit)")
    return value


def _init(args) -> int:
    from ..errors import KinetrackError
    from ..serve.auth import hash_password

    st = _storage(args)
    if st.count_users():
        raise KinetrackError(f"{args.data} already has users; add more with `kinetrack admin user add`")
    st.create_user(
        _check_id(args.username, "username"), hash_password(_password(args.password_file)), "admin", "administrator"
    )
    st.append_audit("cli", "user.create", None, {"username": args.username, "role": "admin"})
    print(f"kinetrack admin: initialised {args.data} with admin {args.username!r}")
    return 0


def _user_add(args) -> int:
    from ..errors import KinetrackError
    from ..serve.auth import hash_password

    st = _storage(args)
    if st.get_user(_check_id(args.username, "username")) is not None:
        raise KinetrackError(f"user {args.username!r} exists")
    st.create_user(args.username, hash_password(_password(args.password_file)), args.role, args.display_name)
    st.append_audit("cli", "user.create", None, {"username": args.username, "role": args.role})
    print(f"kinetrack admin: user {args.username!r} ({args.role})")
    return 0


def _user_list(args) -> int:
    for u in _storage(args).list_users(None, 1000).items:
        print(f"{u['username']}\t{u['role']}\t{'disabled' if u['disabled'] else 'active'}\t{u['display_name']}")
    return 0


def _patient_add(args) -> int:
    from ..errors import KinetrackError

    st = _storage(args)
    pid = _check_id(args.id or "p-" + secrets.token_hex(4), "patient id")
    if st.get_patient(pid) is not None:
        raise KinetrackError(f"patient {pid!r} exists")
    from zoneinfo import ZoneInfo

    try:
        ZoneInfo(args.tz)
    except Exception:
        raise KinetrackError(f"unknown time zone {args.tz!r}") from None
    for c in args.clinician:
        if st.get_user(c) is None:
            raise KinetrackError(f"no user {c!r}")
    st.create_patient(pid, args.name, args.tz, args.placement, args.profile)
    for c in args.clinician:
        st.assign(pid, c)
    st.append_audit("cli", "patient.create", pid, {"clinicians": args.clinician})
    print(pid)
    return 0


def _patient_list(args) -> int:
    for p in _storage(args).list_patients(None, None, None, 1000).items:
        print(f"{p['id']}\t{p['tz']}\t{p['name']}")
    return 0


def _device_add(args) -> int:
    from ..errors import KinetrackError
    from ..serve.auth import new_token

    st = _storage(args)
    if st.get_patient(args.patient) is None:
        raise KinetrackError(f"no patient {args.patient!r}")
    did = _check_id(args.id or "d-" + secrets.token_hex(4), "device id")
    if st.get_device(did) is not None:
        raise KinetrackError(f"device {did!r} exists")
    token, h = new_token("ktd")
    st.create_device(did, args.patient, args.label, h)
    st.append_audit("cli", "device.create", args.patient, {"device_id": did})
    json.dump({"device_id": did, "patient_id": args.patient, "token": token}, sys.stdout)
    print()
    print("kinetrack admin: the token is shown only now; give it to the gateway (--device-token)", file=sys.stderr)
    return 0


def _device_revoke(args) -> int:
    from ..errors import KinetrackError

    st = _storage(args)
    d = st.get_device(args.device_id)
    if d is None:
        raise KinetrackError(f"no device {args.device_id!r}")
    st.set_device_token(args.device_id, None)
    st.append_audit("cli", "device.revoke", d["patient_id"], {"device_id": args.device_id})
    print(f"kinetrack admin: revoked {args.device_id}")
    return 0


def _audit_verify(args) -> int:
    r = _storage(args).verify_audit()
    print(json.dumps(r))
    return 0 if r["ok"] else 1
