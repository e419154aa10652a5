"""Helpers shared by the command groups: deprecated option spellings, user errors."""

from __future__ import annotations

import argparse
import sys

from sstt_mj.config import ConfigError


class UsageError(ConfigError):
    """A bad option value or input file: ``sstt`` prints ``sstt: error: ...``, exit code 2."""


class DeprecatedOption(argparse.Action):
    """An old spelling of an option: stores into the new option's ``dest`` and prints a
    one-line deprecation note to stderr naming the new spelling."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        self.new = new
        kwargs.setdefault("help", f"deprecated spelling of {new}")
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"sstt: note: {option_string} is deprecated; use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_deprecated(parser, old: str, new: str, dest: str, **kwargs) -> None:
    """Accept ``old`` as a deprecated spelling of the option ``new`` (same ``dest``)."""
    parser.add_argument(old, dest=dest, action=DeprecatedOption, new=new,
                        default=argparse.SUPPRESS, **kwargs)
