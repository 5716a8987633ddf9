"""The ``mdwrinkle`` command line: ``run``, ``stability``, ``metrology``, ``sweep``, ``plot``, ``show``.

Each subcommand lives in its own module (mostly :mod:`mdwrinkle.cli.*`); that
module exposes ``add_cli(subparsers)``, which adds its parser and sets
``func`` to a callable taking the parsed arguments and returning an exit
status.

:func:`main` is the one place where errors become messages: whatever a
subcommand raises of the kinds below is printed as one line on stderr,
``mdwrinkle COMMAND: error: ...``, and turned into an exit status:

=========================================  ======  ==============================
raised                                     status  meaning
=========================================  ======  ==============================
:class:`~mdwrinkle.errors.ParameterError`  2       bad input (key, value, file)
:class:`OSError`                           2       a path that cannot be read or
                                                   written (the message names it)
:class:`~mdwrinkle.errors.FolderLocked`    2       the folder is another run's
:class:`~mdwrinkle.errors.RunFailure` and  1       the work itself failed (an
other :class:`~mdwrinkle.errors.MdwrinkleError`            I/O error midway included)
:class:`KeyboardInterrupt` (Ctrl-C)        130     interrupted (128 + SIGINT)
SIGTERM                                    143     terminated (128 + SIGTERM), as
                                                   Ctrl-C: a run checkpoints first
=========================================  ======  ==============================

Anything else is a bug and keeps its traceback.  ``MDWRINKLE_TRACEBACK=1`` in
the environment shows the traceback of the handled kinds too.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading


#: The subcommands and the module that contributes each, in the order ``--help``
#: lists them (a module that does not exist yet is skipped).  A command line
#: that names one imports only its module (a fast start: ``mdwrinkle run``
#: never loads the stability plots, ``mdwrinkle --version`` loads none).
SUBCOMMANDS = {
    "run": "mdwrinkle.cli.run",
    "stability": "mdwrinkle.cli.stability",
    "branch": "mdwrinkle.cli.branch",
    "metrology": "mdwrinkle.cli.metrology",
    "sweep": "mdwrinkle.cli.sweep",
    "plot": "mdwrinkle.cli.plot",
    "show": "mdwrinkle.cli.show",
}

#: Exit status of an interrupted command: 128 + SIGINT, as a shell reports it.
EXIT_INTERRUPTED = 130
#: Exit status of bad input (also argparse's).
EXIT_BAD_INPUT = 2
#: Exit status of a run that failed.
EXIT_FAILURE = 1


class VersionAction(argparse.Action):
    """``--version``: the version and git commit, looked up only when asked for."""

    def __call__(self, parser, namespace, values, option_string=None):
        from mdwrinkle.version import version_text

        print(f"mdwrinkle {version_text()}")
        parser.exit()


def requested_subcommands(argv: list[str] | None) -> tuple[str, ...]:
    """The subcommands whose parsers a command line needs.

    The one it names (its first word that is not an option); all of them for
    ``--help`` or an empty or unknown command (argparse then lists or refuses
    them); none for ``--version`` alone.
    """
    words = sys.argv[1:] if argv is None else list(argv)
    named = next((w for w in words if not w.startswith("-")), None)
    if named in SUBCOMMANDS:
        return (named,)
    if named is None and words and not {"-h", "--help"} & set(words):
        return ()
    return tuple(SUBCOMMANDS)


def build_parser(commands: tuple[str, ...] | None = None) -> argparse.ArgumentParser:
    """The ``mdwrinkle`` parser with the subcommands ``commands`` (default: all)."""
    parser = argparse.ArgumentParser(
        prog="mdwrinkle",
        description="Wrinkling of a bilayer membrane (Concha et al.): simulation and theory.",
    )
    parser.add_argument("--version", action=VersionAction, nargs=0,
                        help="show the version (and git commit of a source checkout) and exit")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in SUBCOMMANDS if commands is None else commands:
        name = SUBCOMMANDS[command]
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a subcommand not built yet
            if exc.name != name:
                raise
            continue
        module.add_cli(subparsers)
    return parser


def error_status(exc: BaseException) -> tuple[int, str] | None:
    """``(exit status, one-line message)`` of a handled exception, or None (a bug)."""
    from mdwrinkle.errors import FolderLocked, MdwrinkleError, ParameterError, describe_os_error

    if isinstance(exc, KeyboardInterrupt):
        signum = getattr(exc, "signum", signal.SIGINT)
        return 128 + signum, _one_line(str(exc)) if str(exc) else "interrupted (Ctrl-C)"
    if isinstance(exc, (ParameterError, FolderLocked)):
        return EXIT_BAD_INPUT, _one_line(in_cli_words(str(exc)))
    if isinstance(exc, MdwrinkleError):
        return EXIT_FAILURE, _one_line(in_cli_words(str(exc)))
    if isinstance(exc, OSError):
        return EXIT_BAD_INPUT, _one_line(describe_os_error(exc))
    return None


#: The library's words for a choice that the command line makes with an option
#: (library messages name arguments, the command line's name options).
CLI_WORDS = {"(overwrite=True)": "(--overwrite)"}


def in_cli_words(text: str) -> str:
    """A library message with the command line's option names (:data:`CLI_WORDS`)."""
    for library, cli in CLI_WORDS.items():
        text = text.replace(library, cli)
    return text


def _one_line(text: str) -> str:
    return " ".join(text.split()) or "(no message)"


def _terminated(signum, frame) -> None:
    from mdwrinkle.errors import Interrupted

    raise Interrupted(signum, "terminated (SIGTERM)")


@contextlib.contextmanager
def sigterm_as_interrupt():
    """While the block runs, SIGTERM raises :class:`~mdwrinkle.errors.Interrupted`
    (as Ctrl-C raises KeyboardInterrupt), so it ends in one line and status 143;
    the previous handler comes back after (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (see the module docstring)."""
    with sigterm_as_interrupt():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    command = "mdwrinkle"
    try:
        parser = build_parser(requested_subcommands(argv))
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_BAD_INPUT
        command = f"mdwrinkle {args.command}"
        return int(args.func(args) or 0)
    except (Exception, KeyboardInterrupt) as exc:
        handled = error_status(exc)
        if handled is None or os.environ.get("MDWRINKLE_TRACEBACK"):
            raise
        status, message = handled
        print(f"{command}: {message}" if isinstance(exc, KeyboardInterrupt)
              else f"{command}: error: {message}", file=sys.stderr, flush=True)
        return status


if __name__ == "__main__":
    sys.exit(main())
