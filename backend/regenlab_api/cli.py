"""The `regenlab` command: the core's commands plus serve, worker and admin."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from regenlab_core.cli import EXIT_INPUT_ERROR
from regenlab_core.cli import main as core_main


def _settings():  # type: ignore[no-untyped-def]
    from .config import Settings

    return Settings()


def cmd_serve(args: argparse.Namespace) -> int:
    """`regenlab serve`: the API with its worker pool (embedded cluster unless a scheduler is set)."""
    from .serve import serve

    settings = _settings()
    if args.demo:
        from .admin import DEMO_EMAIL, DEMO_PASSWORD, seed_demo

        print(seed_demo(settings), flush=True)
        print(f"RegenLab: http://{args.host}:{args.port}/  (demo login {DEMO_EMAIL} / {DEMO_PASSWORD})", flush=True)
    else:
        print(f"RegenLab: http://{args.host}:{args.port}/", flush=True)
    serve(args.host, args.port, settings, workers=args.workers, access_log=args.access_log)
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    """`regenlab worker`: a Dask worker for the configured external scheduler."""
    from .serve import run_worker

    run_worker(_settings())
    return 0


def cmd_create_user(args: argparse.Namespace) -> int:
    """`regenlab admin create-user`: an account in a clinic (created if new)."""
    from .admin import AdminError, create_user_command

    try:
        user = create_user_command(_settings(), email=args.email, password=args.password, clinic=args.clinic,
                                   role=args.role)
    except AdminError as error:
        print(f"regenlab admin create-user: error: {error}", file=sys.stderr)
        return EXIT_INPUT_ERROR
    clinic = "new clinic" if user.clinic_created else "clinic"
    print(f"created {user.role} {user.email} in {clinic} {user.clinic_name!r}")
    return 0


def cmd_seed_demo(_args: argparse.Namespace) -> int:
    """`regenlab admin seed-demo`: the demo clinic, login and demo trials (idempotent)."""
    from .admin import seed_demo

    summary = seed_demo(_settings())
    print(summary)
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be 1 or more, not {value}")
    return value


def register_service_commands(commands: argparse._SubParsersAction) -> None:
    """serve, worker and admin subcommands."""
    serve = commands.add_parser("serve", help="run the web service and its worker pool")
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on")
    serve.add_argument("--port", type=int, default=8000, help="port to listen on")
    serve.add_argument("--demo", action="store_true", help="create the demo clinic, login and trials first")
    serve.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                       help="HTTP worker processes (default: one per CPU, 2 to 4); job dispatch runs once, in the "
                            "supervising process")
    serve.add_argument("--access-log", action="store_true",
                       help="log every request (off by default: it costs throughput)")
    serve.set_defaults(run=cmd_serve)

    worker = commands.add_parser("worker", help="run a worker for an external scheduler (REGENLAB_SCHEDULER_ADDRESS)")
    worker.set_defaults(run=cmd_worker)

    admin = commands.add_parser("admin", help="accounts and demo data")
    admin_commands = admin.add_subparsers(dest="admin_command", required=True, metavar="ACTION")
    create = admin_commands.add_parser("create-user", help="create a user account")
    create.add_argument("--email", required=True)
    create.add_argument("--password", required=True)
    create.add_argument("--clinic", required=True, help="clinic name (created if it does not exist)")
    create.add_argument("--role", required=True, choices=["admin", "clinician", "researcher"])
    create.set_defaults(run=cmd_create_user)
    seed = admin_commands.add_parser("seed-demo", help="create the demo clinic, user and trials")
    seed.set_defaults(run=cmd_seed_demo)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `regenlab` command."""
    return core_main(argv, registrars=(register_service_commands,))


if __name__ == "__main__":
    sys.exit(main())
