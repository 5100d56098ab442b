"""``axiswatch user ...`` and ``axiswatch token ...``: accounts, offline on the data dir."""

from __future__ import annotations

import argparse
import getpass
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from backend.db import Database


def add_parser(sub: argparse._SubParsersAction) -> None:
    user = sub.add_parser("user", help="manage users (people who log in)")
    usub = user.add_subparsers(dest="user_command", required=True)
    create = usub.add_parser("create", help="create a user")
    create.add_argument("--data-dir", type=Path, default=None)
    create.add_argument("--username", required=True)
    create.add_argument("--role", required=True, choices=["viewer", "engineer", "admin"])
    create.add_argument(
        "--password-stdin",
        action="store_true",
        help="read the password from standard input (else prompt)",
    )
    create.set_defaults(func=run_user_create)
    ulist = usub.add_parser("list", help="list users")
    ulist.add_argument("--data-dir", type=Path, default=None)
    ulist.set_defaults(func=run_user_list)

    token = sub.add_parser("token", help="manage API tokens (shop-floor PCs, scripts)")
    tsub = token.add_subparsers(dest="token_command", required=True)
    tcreate = tsub.add_parser(
        "create", help="create a token; it is printed once, alone on the last line"
    )
    tcreate.add_argument("--data-dir", type=Path, default=None)
    tcreate.add_argument(
        "--role", required=True, choices=["uploader", "viewer", "engineer", "admin"]
    )
    tcreate.add_argument(
        "--machine",
        action="append",
        default=[],
        help="machine the token may upload to (repeatable; default all)",
    )
    tcreate.add_argument("--name", default="", help="a label, e.g. the PC's name")
    tcreate.add_argument(
        "--expires-days",
        type=float,
        default=365.0,
        help="lifetime in days (default 365; 0 = never)",
    )
    tcreate.set_defaults(func=run_token_create)
    tlist = tsub.add_parser("list", help="list tokens (never the tokens themselves)")
    tlist.add_argument("--data-dir", type=Path, default=None)
    tlist.set_defaults(func=run_token_list)
    revoke = tsub.add_parser("revoke", help="revoke a token by id")
    revoke.add_argument("--data-dir", type=Path, default=None)
    revoke.add_argument("id", type=int)
    revoke.set_defaults(func=run_token_revoke)


def _db(args: argparse.Namespace) -> Database:
    from backend import migrations
    from backend.db import Database
    from backend.settings import get_settings

    settings = get_settings(data_dir=args.data_dir)
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    # Beside a running server: no checkpoints from this process (storage.single_writer).
    db = Database(settings.resolved_database_url, checkpoints=False)
    migrations.upgrade(db.engine)
    return db


def run_user_create(args: argparse.Namespace) -> int:
    from backend.api.routes.auth import create_user

    if args.password_stdin:
        password = sys.stdin.readline().rstrip("\n")
    else:
        password = getpass.getpass(f"password for {args.username}: ")
        if getpass.getpass("again: ") != password:
            print("axiswatch user create: the passwords differ", file=sys.stderr)
            return 2
    try:
        user = create_user(_db(args), args.username, password, args.role)
    except ValueError as exc:
        print(f"axiswatch user create: {exc}", file=sys.stderr)
        return 2
    print(f"created user {user['username']} ({user['role']})")
    return 0


def run_user_list(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from backend.models import User

    with _db(args).read() as session:
        for u in session.scalars(select(User).order_by(User.username)):
            print(f"{u.username:24s} {u.role:9s} {'disabled' if u.disabled else ''}")
    return 0


def run_token_create(args: argparse.Namespace) -> int:
    from backend.api.routes.auth import create_token

    days = None if args.expires_days == 0 else args.expires_days
    view, token = create_token(_db(args), args.role, list(args.machine), args.name, days)
    scope = ", ".join(view["machines"]) or "all machines"
    expires = view["expires_at"].isoformat(timespec="seconds") if view["expires_at"] else "never"
    print(
        f"token {view['id']} ({view['role']}, {scope}, expires {expires}); "
        "store it now, it is not shown again:"
    )
    print(token)
    return 0


def run_token_list(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from backend.models import ApiToken

    with _db(args).read() as session:
        for t in session.scalars(select(ApiToken).order_by(ApiToken.id)):
            state = "revoked" if t.revoked_at else "active"
            print(
                f"{t.id:4d} {t.prefix}... {t.role:9s} {state:8s} {','.join(t.machines) or '*'} "
                f"{t.name}"
            )
    return 0


def run_token_revoke(args: argparse.Namespace) -> int:
    from backend.models import ApiToken, utcnow

    with _db(args).write() as session:
        row = session.get(ApiToken, args.id)
        if row is None:
            print(f"axiswatch token revoke: no token {args.id}", file=sys.stderr)
            return 2
        row.revoked_at = row.revoked_at or utcnow()
    print(f"revoked token {args.id}")
    return 0
