"""Argument types of the ``exo`` command line (numbers checked where they are parsed) and
:func:`lazy`, a command imported only when it runs.
"""

from __future__ import annotations

import argparse
import importlib
import math
from collections.abc import Callable


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from exc
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from exc


def _above_zero[T: (int, float)](value: T, text: str, strict: bool) -> T:
    if value < 0 or (strict and value == 0):
        raise argparse.ArgumentTypeError(f"{text} must be {'above 0' if strict else '0 or more'}")
    return value


def positive(text: str) -> float:
    """A finite number above zero (a rate, a duration)."""
    return _above_zero(_number(text), text, strict=True)


def non_negative(text: str) -> float:
    """A finite number at or above zero (a noise level, a speed factor, a wait)."""
    return _above_zero(_number(text), text, strict=False)


def positive_int(text: str) -> int:
    """A whole number above zero (a count of workers, a port)."""
    return _above_zero(_integer(text), text, strict=True)


def non_negative_int(text: str) -> int:
    """A whole number at or above zero (a count of retries)."""
    return _above_zero(_integer(text), text, strict=False)


def lazy(target: str) -> Callable[[argparse.Namespace], int]:
    """The command ``"package.module:function"``, imported when it first runs (so that
    building the parser, ``exo --help``, loads none of the command's modules).
    """
    module, _, name = target.partition(":")

    def run(args: argparse.Namespace) -> int:
        return int(getattr(importlib.import_module(module), name)(args))

    run.__name__ = name
    run.__qualname__ = target
    return run


class HelpFormatter(argparse.HelpFormatter):
    """Help that shows each option's default, unless it has none worth showing (None, a flag
    that is off, an empty string) or its help already says it.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False
            or default in ("", argparse.SUPPRESS)
            or not (action.option_strings or action.nargs in (argparse.OPTIONAL, "*"))
        ):
            return text
        return f"{text} (default: %(default)s)"


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` with :class:`HelpFormatter`; its sub-command parsers are of
    this class too (``add_subparsers`` builds them with the parent's class).
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
