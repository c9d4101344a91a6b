"""``mailbot token ...``: the tokens that open the daemon's HTTP API, whether or not it runs.

``token create --role staff|operator [--name NAME]`` prints a new token's secret, once: only its
SHA-256 is kept, so a secret lost is a token to revoke and make again. ``token list`` shows the
tokens (never a secret), ``token revoke ID`` withdraws one (the daemon refuses it from its next
request on). Every one takes ``--db FILE`` (the daemon's database, default as for ``mailbot
queue``: :func:`navigation.cli.queue.default_db`) and ``--json``.

The operator's own token is not here: it is in ``mailbot serve --token-file FILE``, made at the
daemon's first start.
"""

import argparse
import time
from pathlib import Path

from navigation.cli._common import emit, whole
from navigation.cli.queue import default_db

__all__ = ["add_parsers"]

_ROLES = ("operator", "staff")


def _open(args: argparse.Namespace):
    from navigation.daemon.tokens import TokenStore

    return TokenStore.open(args.db or default_db())


def _when(unix_s: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(unix_s))


def _who(token) -> str:
    return f"{token.role}, {token.name}" if token.name else token.role


def _line(token) -> str:
    revoked = f", revoked {_when(token.revoked_at)}" if token.revoked_at is not None else ""
    name = token.name or "(no name)"
    return f"#{token.id} {token.role:8s} {name}: created {_when(token.created_at)}{revoked}"


def _create(args: argparse.Namespace) -> int:
    with _open(args) as store:
        token, secret = store.create(args.role, name=args.name)
    emit(
        {**token.as_dict(), "secret": secret},
        json=args.json,
        line=f"token #{token.id} ({_who(token)}): {secret}\n"
        f"the secret is shown only now: give it to its holder; "
        f"`mailbot token revoke {token.id}` withdraws it",
    )
    return 0


def _list(args: argparse.Namespace) -> int:
    with _open(args) as store:
        tokens = store.tokens()
    emit(
        [t.as_dict() for t in tokens],
        json=args.json,
        line=lambda: "\n".join([_line(t) for t in tokens] or ["no tokens"]),
    )
    return 0


def _revoke(args: argparse.Namespace) -> int:
    with _open(args) as store:
        token = store.revoke(args.id)
    emit(
        token.as_dict(),
        json=args.json,
        line=f"revoked token #{token.id} ({_who(token)}); the daemon refuses it from now on",
    )
    return 0


def add_parsers(groups: argparse._SubParsersAction) -> None:
    token = groups.add_parser(
        "token",
        help="tokens of the HTTP API: create, list, revoke",
        description="The tokens that open the daemon's HTTP API and web page (kept in its "
        "database, as SHA-256 digests); works whether or not the daemon runs.",
    )
    sub = token.add_subparsers(dest="command", metavar="COMMAND", required=True)
    db_help = f"the daemon's database (default {default_db()})"

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--db", type=Path, help=db_help)
        p.add_argument("--json", action="store_true", help="print JSON on stdout")

    create = sub.add_parser(
        "create",
        help="make a token and print its secret, once",
        description="Make a token and print its secret: it is shown only now.",
    )
    create.add_argument(
        "--role",
        required=True,
        choices=_ROLES,
        help="operator: everything; staff: request deliveries, see the queue, cancel their "
        "own, press STOP",
    )
    create.add_argument("--name", default="", help='whose token it is ("Recepción")')
    common(create)
    create.set_defaults(handler=_create)

    ls = sub.add_parser(
        "list", help="the tokens (never their secrets)", description="List the tokens."
    )
    common(ls)
    ls.set_defaults(handler=_list)

    revoke = sub.add_parser(
        "revoke",
        help="withdraw a token",
        description="Withdraw a token: the daemon refuses it from its next request on.",
    )
    revoke.add_argument(
        "id",
        type=whole(1, "give a token's number (see `mailbot token list`)"),
        help="the token's number",
    )
    common(revoke)
    revoke.set_defaults(handler=_revoke)
