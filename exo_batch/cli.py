"""``exo batch``: the command line."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from exo_cli import args as cli_args

EPILOG = """\
MANIFEST is a .yaml or .csv file listing the trials, or a folder or glob of bag folders
(with --config). Outputs under --out: trials/<id>/ (output bag, summary, result.json),
failed/<id>.json, dataset.parquet and dataset.csv (one row per trial and leg),
failures.csv, curves.csv/.parquet/.png (mean +/- SD torque over the gait cycle per
condition). Rerunning skips trials whose inputs are unchanged and retries failed ones.
Exit status: 0 all trials done, 1 some failed, 2 bad manifest or no cluster, 130 interrupted.
See docs/batch.md.
"""


def add_parser(sub: Any) -> None:
    """Register ``exo batch``."""
    b = sub.add_parser(
        "batch", help="many trials on a Dask cluster, with a dataset table",
        description="Process every trial of a manifest on Dask (one task per trial).",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    b.add_argument("manifest", help="trials: a .yaml/.csv manifest, or a folder/glob of bags")
    b.add_argument("--out", required=True, help="output folder (created; reused on rerun)")
    b.add_argument("--config", help="config for every trial (a glob, or a manifest without one)")
    b.add_argument("--workers", type=cli_args.positive_int, default=None,
                   help="local worker processes (default: one per CPU)")
    b.add_argument("--scheduler", help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    b.add_argument("--dashboard", type=cli_args.positive_int, default=None, metavar="PORT",
                   help="serve the Dask dashboard on 127.0.0.1:PORT (default: off)")
    b.add_argument("--retries", type=cli_args.non_negative_int, default=1,
                   help="times a trial is retried after its worker died (local cluster)")
    b.add_argument("--no-bag", action="store_true",
                   help="write no output bag per trial (table and curves only)")
    b.add_argument("--quiet", action="store_true", help="print failures and the summary only")
    b.set_defaults(func=cmd_batch)


def cmd_batch(args: argparse.Namespace) -> int:
    """Run a batch and print its summary."""
    from exo_batch.manifest import load_manifest
    from exo_batch.runner import BatchError, run_batch

    specs = load_manifest(args.manifest, args.config)
    try:
        report = run_batch(
            specs, args.out, workers=args.workers, scheduler=args.scheduler,
            write_bag=not args.no_bag, mode="quiet" if args.quiet else "bar",
            dashboard=args.dashboard, retries=args.retries,
        )
    except BatchError as exc:
        print(f"exo batch: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("exo batch: interrupted; completed trials are kept, rerun the same command "
              "to continue", file=sys.stderr)
        return 130
    print(f"exo batch: {report.line()}")
    for tid, reason in report.failed.items():
        print(f"  failed {tid}: {reason}")
    tables = [str(p) for p in report.written if p.suffix in (".parquet", ".png")]
    if tables:
        print("wrote " + ", ".join(tables))
    return 1 if report.failed else 0
