"""Errors a user can fix, and how every ``python -m cg.*`` command reports them: one line, exit code 2.

Anything else is a bug of ours and keeps its traceback.
"""
from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import NoReturn

from hydra.errors import CompactHydraException, InstantiationException

USAGE_ERROR = 2  # what argparse exits with for a bad command line; bad input in general exits the same
INTERRUPTED = 130  # 128 + SIGINT: what a shell reports for a command stopped by Ctrl-C


class CommandLine(argparse.ArgumentParser):
    """argparse's parser (and its subcommands') whose usage errors end as all bad input does: one line on stderr,
    exit code 2, where argparse prints its usage block first."""

    def error(self, message: str) -> NoReturn:
        self.exit(USAGE_ERROR, f"error: {message} (see {self.prog} --help)\n")


class UserError(Exception):
    """Bad input (a config value, a file, a run id): the message names it and says what was expected."""


class ConfigError(UserError, ValueError):
    """A config value that cannot work, found before any run is created."""


def one_line(error: BaseException) -> str:
    """The message on one line. Ours are complete; Hydra's give the reason in a cause (OmegaConf's, whose
    further lines are full keys and object types) and append the config search path."""
    if isinstance(error, UserError):
        return _fold(str(error))
    parts = [_fold(str(error).split("Config search path:")[0]) or type(error).__name__]
    cause = error.__cause__
    while cause is not None:
        lines = [line.strip() for line in str(cause).splitlines() if line.strip()]
        if lines and lines[0] not in parts[-1]:
            parts.append(lines[0])
        cause = cause.__cause__
    return ": ".join(parts)


def first_line(error: BaseException) -> str:
    """The first line of the message (a library's further lines are detail), or the error's type if it has none."""
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _fold(text: str) -> str:
    return " ".join(text.split())


def is_user_error(error: BaseException) -> bool:
    """Ours, or Hydra's for a command line or config that does not compose (an override of a missing key,
    an unknown option, a syntax error); a failing ``_target_`` is a bug and keeps its traceback."""
    if isinstance(error, UserError):
        return True
    return isinstance(error, CompactHydraException) and not isinstance(error, InstantiationException)


class QuietAfterCtrlC(logging.Filter):
    """Drops a log record that carries a Ctrl-C (its exception a ``KeyboardInterrupt``) and every record after
    it: a library that logs the interrupt it unwinds through (Optuna's stopped trial and then its value,
    SQLAlchemy's pool returning a connection) would print a traceback, where the command says ``interrupted``."""

    def __init__(self) -> None:
        super().__init__()
        self.interrupted = False

    def filter(self, record: logging.LogRecord) -> bool:
        self.interrupted = self.interrupted or bool(record.exc_info and record.exc_info[0] is KeyboardInterrupt)
        return not self.interrupted


@contextmanager
def reported(*loggers: logging.Logger) -> Iterator[None]:
    """Turn a user error raised inside into ``error: <one line>`` on stderr and exit code 2, and Ctrl-C into
    ``interrupted`` and the shell's code for it, 130 (what was running has ended its run KILLED).

    From a Ctrl-C on, :class:`QuietAfterCtrlC` silences ``loggers`` (a logger's filter sees only its own
    records) and whatever reaches stderr through Python's last resort or the root logger's handlers."""
    quiet = QuietAfterCtrlC()
    guarded = [*loggers, *logging.getLogger().handlers, *filter(None, [logging.lastResort])]
    for guard in guarded:
        guard.addFilter(quiet)
    try:
        yield
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(INTERRUPTED) from None
    except Exception as error:
        if not is_user_error(error):
            raise
        print(f"error: {one_line(error)}", file=sys.stderr)
        raise SystemExit(USAGE_ERROR) from None
    finally:
        for guard in guarded:
            guard.removeFilter(quiet)
