"""``gnc campaign``: verification campaigns (`gnc.campaign`).

- ``run FILE --out DIR [--scheduler tcp://host:port] [--jobs N] [--logs worst|all|none]``:
  run (or resume) the campaign file into DIR (process pool, one worker per core, or a Dask
  cluster); prints the pass rate and the most violated runs.
- ``report DIR [--html FILE]``: the HTML report of a results folder.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gnc.cli._args import positive_int

__all__ = ["register"]

_CAMPAIGN_MODULES = ("rtamt", "pyarrow", "distributed", "dask", "scipy", "matplotlib", "tqdm")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``campaign`` sub-command."""
    p = sub.add_parser("campaign", help="verification campaigns: Monte Carlo, STL, report")
    csub = p.add_subparsers(dest="job", required=True, metavar="JOB")
    r = csub.add_parser("run", help="run (or resume) a campaign file")
    r.add_argument("file", type=Path, help="campaign TOML file (gnc/campaign/spec.py)")
    r.add_argument("--out", type=Path, required=True, help="results folder (resumable)")
    r.add_argument("--jobs", type=positive_int, help="local worker processes (default: cores)")
    r.add_argument("--scheduler", help="Dask distributed scheduler address, e.g. tcp://host:8786")
    r.add_argument(
        "--logs",
        choices=("worst", "all", "none"),
        default="worst",
        help="run logs kept: the campaign's keep_worst worst runs (default), all or none",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_run)
    rep = csub.add_parser("report", help="HTML report of a results folder")
    rep.add_argument("folder", type=Path, help="results folder of 'gnc campaign run'")
    rep.add_argument("--html", type=Path, help="report file (default: FOLDER/report.html)")
    rep.set_defaults(func=_report)


def _needs_campaign(exc: ImportError) -> None:
    from gnc.errors import DependencyError

    top = (getattr(exc, "name", "") or "").partition(".")[0]
    if isinstance(exc, ModuleNotFoundError) and top in _CAMPAIGN_MODULES:
        raise DependencyError(
            f"'gnc campaign' needs {top} (the campaign extra): pip install 'basin-gnc[campaign]'"
        ) from None
    raise exc


def _run(args: argparse.Namespace) -> int:
    try:
        from gnc.campaign.runner import run_campaign, worst_runs
        from gnc.campaign.spec import CampaignSpec
        from gnc.campaign.store import CampaignStore
    except ImportError as exc:
        _needs_campaign(exc)
    spec = CampaignSpec.from_toml(args.file)
    s = run_campaign(
        spec,
        args.out,
        jobs=args.jobs,
        scheduler=args.scheduler,
        logs=args.logs,
        progress=not args.no_progress,
    )
    from gnc.campaign.report import wilson_interval

    lo, hi = wilson_interval(s.n_passed, s.n_runs)
    print(
        f"{spec.name}: {s.n_passed}/{s.n_runs} runs passed ({s.n_new} new), pass rate "
        f"{s.n_passed / max(s.n_runs, 1):.3f} [95 % Wilson {lo:.3f}, {hi:.3f}]"
    )
    rows = CampaignStore(args.out).rows()
    reqs = [r.name for r in spec.requirements]
    for row in worst_runs(rows, 5):
        robs = ", ".join(f"{n} {row.get(f'rob.{n}', float('nan')):+.3g}" for n in reqs)
        why = f" error: {row['error']}" if row.get("error") else ""
        print(f"  run {row['run_id']:>5}  passed={row['passed']!s:5}  {robs}{why}")
    print(f"results: {s.results}")
    return 0


def _report(args: argparse.Namespace) -> int:
    try:
        from gnc.campaign.report import write_report
    except ImportError as exc:
        _needs_campaign(exc)
    path = write_report(args.folder, html=args.html)
    print(f"report: {path}")
    return 0
