"""What every command of the project shares on its command line: the help's layout, and the
argument types that reject bad values with an argparse error (never a traceback).

* :func:`command_parser` builds an ``ArgumentParser`` whose usage line reads
  ``python -m package.module``, whose description is the module's docstring as plain text (reST
  roles and literals unwrapped by :func:`plain_text`), and whose options list their defaults.
* :func:`positive_int`, :func:`non_negative_int`, :func:`finite_float`, :func:`positive_float`,
  :func:`non_negative_float` and :func:`at_least` are ``type=`` callables: a value out of range or
  not finite is reported by argparse as ``argument --name: invalid ... value``, with the reason.
* :func:`add_ray_argument` adds ``--ray [ADDRESS]``, the same on every command that can run on Ray.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable

__all__ = [
    "RAY_LOCAL",
    "HelpFormatter",
    "add_ray_argument",
    "at_least",
    "check_ray_argument",
    "command_parser",
    "finite_float",
    "non_negative_float",
    "non_negative_int",
    "plain_text",
    "positive_float",
    "positive_int",
]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Every option's default in its help, and the description as written."""


class _Parser(argparse.ArgumentParser):
    """An option added without help text gets ``default: ...`` as its help (argparse shows the
    default only of options that have some help)."""

    def add_argument(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        if "help" not in kwargs:
            kwargs["help"] = "default: %(default)s"
        return super().add_argument(*args, **kwargs)


_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|obj|exc|math):`~?([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")


def plain_text(doc: str) -> str:
    """``doc`` (a module docstring) with its reST markup unwrapped: ``:func:`a.b``` → ``a.b``,
    double-backquoted literals → their text, ``.. math::`` → ``math:``."""
    text = _ROLE.sub(r"\1", doc)
    text = _LITERAL.sub(r"\1", text)
    return text.replace(".. math::", "math:").strip()


def command_parser(module: str, doc: str | None) -> argparse.ArgumentParser:
    """The parser of command ``python -m module``, described by ``doc`` as plain text.

    :param module: the module run with ``python -m`` (its ``__spec__.name``, or ``__name__``).
    :param doc: the module's docstring.
    """
    return _Parser(
        prog=f"python -m {module}",
        description=plain_text(doc or ""),
        formatter_class=HelpFormatter,
    )


def _number(text: str, kind: type) -> float:
    try:
        value = kind(text)
    except ValueError:
        expected = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    value = int(_number(text, int))
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    value = int(_number(text, int))
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """A finite number."""
    return float(_number(text, float))


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    value = finite_float(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"expected a non-negative number, got {text!r}")
    return value


def at_least(minimum: int) -> Callable[[str], int]:
    """An integer >= ``minimum`` (for limits such as ``--starts (>= 12)``)."""

    def parse(text: str) -> int:
        value = int(_number(text, int))
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


RAY_LOCAL = "local"
"""The Ray address that means a Ray instance started on this machine (``--ray`` alone)."""


def add_ray_argument(parser: argparse.ArgumentParser, *, what: str) -> None:
    """``--ray [ADDRESS]``: run ``what`` on Ray; alone, on a local Ray instance (``"local"``).

    :param parser: the command's parser.
    :param what: what is distributed, for the help (e.g. ``"the cells"``).
    """
    parser.add_argument(
        "--ray",
        nargs="?",
        const=RAY_LOCAL,
        default=None,
        metavar="ADDRESS",
        help=f"distribute {what} over Ray (needs the [rllib] extra): alone, a local Ray instance; "
        "with an address ('auto' after `ray start --head`, or ray://host:10001), that cluster",
    )


def check_ray_argument(parser: argparse.ArgumentParser, address: str | None) -> None:
    """``parser.error`` if ``--ray`` is given and Ray is not installed (before any work)."""
    import importlib.util

    if address is not None and importlib.util.find_spec("ray") is None:
        parser.error('argument --ray: needs Ray: pip install torch==2.13.0 -e ".[rllib]"')
