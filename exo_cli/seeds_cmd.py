"""``exo seeds [000|001|003|004|all]``: the seed papers' figures beside ours."""

from __future__ import annotations

import argparse

SEED_NAMES = ("000", "001", "003", "004")
"""The keys of :data:`validation.seeds.SEEDS`, named here so that the parser need not
import it (it loads Pinocchio)."""


def cmd_seeds(args: argparse.Namespace) -> int:
    """Print each requested seed's side-by-side table, cross-checks and notes."""
    from validation.seeds import SEEDS

    names = list(SEEDS) if args.seed == "all" else [args.seed]
    print("\n\n".join(SEEDS[name]().format() for name in names))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``seeds`` subcommand on ``exo``'s subparsers."""
    p = subparsers.add_parser("seeds", help="rerun the seed papers' scenarios, theirs vs ours")
    p.add_argument("seed", nargs="?", default="all", choices=[*SEED_NAMES, "all"],
                   help="which seed (default: all)")
    p.set_defaults(func=cmd_seeds)
    return p
