"""``exo --help`` and every sub-command's help, as a newcomer reads them."""

import argparse
import subprocess
import sys

from exo_cli.main import build_parser


def _parsers(parser, name="exo"):
    """Every (command line, parser) below ``parser``, depth first."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, p in action.choices.items():
                yield from _parsers(p, f"{name} {sub}")


def _commands(parser):
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub, sub._choices_actions


def test_top_level_help_describes_every_command():
    out = subprocess.run(
        [sys.executable, "-m", "exo_cli.main", "--help"], capture_output=True, text=True,
        check=True,
    ).stdout
    sub, helps = _commands(build_parser())
    assert {h.dest for h in helps} == set(sub.choices)  # every command has a help line
    flat = " ".join(out.split())
    for h in helps:
        assert h.help, h.dest
        assert f"{h.dest} {h.help}" in flat, h.dest
    assert "``" not in out
    assert "`" not in out


def test_every_argument_has_help_and_no_rst_markup():
    missing, markup = [], []
    for cmd, p in _parsers(build_parser()):
        texts = [p.description or "", p.epilog or ""]
        for a in p._actions:
            if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            if not a.help:
                missing.append(f"{cmd} {a.option_strings or a.dest}")
            texts.append(a.help or "")
        markup += [f"{cmd}: {t}" for t in texts if "`" in t or ":func:" in t or ":class:" in t]
    assert not missing, missing
    assert not markup, markup


def test_defaults_and_units_shown():
    synth = dict(_parsers(build_parser()))["exo synth"].format_help()
    flat = " ".join(synth.split())
    assert "subject mass, kg (default: 65.0)" in flat
    assert "subject height, m (default: 1.78)" in flat
    assert "random seed (same seed, same bag) (default: 0)" in flat
    # flags that are off and options without a default show no "(default: None/False)"
    assert "(default: None)" not in flat
    assert "(default: False)" not in flat
