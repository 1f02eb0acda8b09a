"""The HTML report of a campaign folder: pass rates with confidence intervals, metric and
robustness distributions, sensitivity of each metric to each parameter, the worst runs.

- Pass rate: the fraction of runs that passed (the scenario's own legs and every requirement)
  and per requirement, each with its 95 % Wilson score interval (`wilson_interval`).
- Sensitivity: Spearman's rank correlation of every numeric parameter with every metric and
  robustness (``scipy.stats.spearmanr``): monotone effects, robust to the metrics' units and
  outliers; shown as a table of coefficients and a heat map.
- The worst runs (lowest `gnc.campaign.runner.score`) with their parameters and, where their
  logs are kept, their trajectories (`gnc.sim.plots.trajectory_figure`).

Figures are embedded in the one HTML file (PNG, base64), so the report can be mailed.
"""

from __future__ import annotations

import base64
import html
import io
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from gnc.campaign.runner import score, worst_runs
from gnc.campaign.store import CampaignStore
from gnc.errors import ArgumentError

__all__ = ["sensitivity", "wilson_interval", "write_report"]

#: Metrics shown first in the distributions (when present), then the robustness columns.
_MAIN_METRICS = (
    "metric.vs_goal.position_rmse_m",
    "metric.vs_goal.yaw_rmse_deg",
    "metric.vs_reference.position_max_m",
    "metric.duration_s",
    "metric.thrust_impulse_N_s",
    "metric.legs_passed",
)


def wilson_interval(k: int, n: int, *, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (default 95 %).

    ``(p + z^2 / 2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)``; ``(0, 1)`` for
    ``n = 0``.

    Examples
    --------
    >>> lo, hi = wilson_interval(8, 10)
    >>> round(lo, 4), round(hi, 4)
    (0.4902, 0.9433)
    """
    if n <= 0:
        return 0.0, 1.0
    if not 0 <= k <= n:
        raise ArgumentError(f"k must be in [0, n], got k = {k}, n = {n}")
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def _numeric(values: list) -> np.ndarray | None:
    try:
        a = np.array([np.nan if v is None else v for v in values], dtype=float)
    except (TypeError, ValueError):
        return None
    return a


def sensitivity(
    columns: dict[str, list], params: list[str], outputs: list[str]
) -> dict[tuple[str, str], float]:
    """Spearman rank correlation of each numeric parameter with each output.

    Pairs with fewer than 3 finite samples, or a constant side, give NaN.
    """
    from scipy.stats import spearmanr

    out: dict[tuple[str, str], float] = {}
    for p in params:
        x = _numeric(columns[p])
        for o in outputs:
            y = _numeric(columns[o])
            if x is None or y is None:
                out[p, o] = math.nan
                continue
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
                out[p, o] = math.nan
                continue
            out[p, o] = float(spearmanr(x[ok], y[ok]).statistic)
    return out


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return f'<img src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}">'


def _histograms(columns: dict[str, list], names: list[str]) -> str:
    from gnc.sim.plot_style import STYLE, pyplot

    plt = pyplot()
    shown = [n for n in names if (a := _numeric(columns[n])) is not None and np.isfinite(a).any()]
    if not shown:
        return "<p>No numeric metrics.</p>"
    ncol = 3
    nrow = math.ceil(len(shown) / ncol)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(nrow, ncol, figsize=(10, 2.6 * nrow), squeeze=False)
        for ax, name in zip(axes.flat, shown, strict=False):
            a = _numeric(columns[name])
            a = a[np.isfinite(a)]
            ax.hist(a, bins=min(30, max(5, int(np.sqrt(a.size)))), color="tab:blue", alpha=0.8)
            if name.startswith("rob."):
                ax.axvline(0.0, color="tab:red", lw=1.2)
            ax.set_title(name.split(".", 1)[1], fontsize=8)
        for ax in list(axes.flat)[len(shown) :]:
            ax.set_visible(False)
        fig.tight_layout()
        return _png(fig)


def _pass_rates(rates: list[tuple[str, int, int]]) -> str:
    from gnc.sim.plot_style import STYLE, pyplot

    plt = pyplot()
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(7, 0.45 * len(rates) + 1.2))
        for i, (_name, k, n) in enumerate(rates):
            lo, hi = wilson_interval(k, n)
            p = k / n if n else math.nan
            ax.errorbar(p, i, xerr=[[p - lo], [hi - p]], fmt="o", color="tab:blue", capsize=4)
        ax.set_yticks(range(len(rates)), [r[0] for r in rates])
        ax.set_xlim(-0.02, 1.02)
        ax.set_xlabel("pass rate (95 % Wilson interval)")
        fig.tight_layout()
        return _png(fig)


def _heatmap(sens: dict[tuple[str, str], float], params: list[str], outputs: list[str]) -> str:
    from gnc.sim.plot_style import pyplot

    plt = pyplot()
    m = np.array([[sens[p, o] for o in outputs] for p in params])
    fig, ax = plt.subplots(figsize=(1.0 + 0.9 * len(outputs), 0.9 + 0.45 * len(params)))
    im = ax.imshow(np.nan_to_num(m), cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    for (i, j), v in np.ndenumerate(m):
        ax.text(j, i, "" if math.isnan(v) else f"{v:+.2f}", ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(outputs)), [o.split(".", 1)[1] for o in outputs], rotation=40,
                  ha="right", fontsize=7)  # fmt: skip
    ax.set_yticks(range(len(params)), [p.split(".", 1)[1] for p in params], fontsize=7)
    ax.grid(False)
    fig.colorbar(im, ax=ax, label="Spearman rank correlation")
    fig.tight_layout()
    return _png(fig)


def _table(rows: list[dict], cols: list[str]) -> str:
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{cell(r.get(c))}</td>" for c in cols) + "</tr>" for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def write_report(
    folder: str | os.PathLike[str], *, html: str | os.PathLike[str] | None = None
) -> Path:
    """Write the HTML report of a campaign folder; return its path (default
    ``FOLDER/report.html``)."""
    import html as _html

    store = CampaignStore(folder)
    campaign = store.campaign()
    rows = store.rows()
    if not rows:
        raise ArgumentError(f"{folder} holds no finished run yet")
    table = store.table()
    columns = table.to_pydict()
    params = [c for c in columns if c.startswith("param.") and _numeric(columns[c]) is not None]
    robs = [c for c in columns if c.startswith("rob.")]
    metrics = [c for c in _MAIN_METRICS if c in columns]
    outputs = metrics + robs
    reqs = [r["name"] for r in campaign.get("requirements", [])]
    n = len(rows)
    rates = [("all (scenario and requirements)", sum(bool(r["passed"]) for r in rows), n)]
    rates.append(("scenario legs", sum(bool(r.get("scenario_passed")) for r in rows), n))
    rates += [(f"requirement {q}", sum(bool(r.get(f"pass.{q}")) for r in rows), n) for q in reqs]
    parts = [f"<h1>Campaign {_html.escape(campaign['name'])}</h1>"]
    errors = sum(bool(r.get("error")) for r in rows)
    hashes = sorted({str(r.get("bundle_hash")) for r in rows})
    sc = campaign["scenario"]
    parts.append(
        f"<p>{n} runs ({errors} ended in an error); scenario {_html.escape(sc['name'])} on "
        f"{_html.escape(sc['vessel'])}, plant {_html.escape(sc['plant']['kind'])}; design "
        f"{_html.escape(campaign['method'])}, seed {campaign['seed']}; bundle "
        f"{_html.escape(', '.join(h[:16] for h in hashes))}.</p>"
    )
    parts.append("<h2>Pass rates</h2>")
    rate_rows = []
    for name, k, m in rates:
        lo, hi = wilson_interval(k, m)
        rate_rows.append({"what": name, "passed": k, "runs": m, "rate": k / m, "95 % low": lo,
                          "95 % high": hi})  # fmt: skip
    parts.append(_table(rate_rows, ["what", "passed", "runs", "rate", "95 % low", "95 % high"]))
    parts.append(_pass_rates(rates))
    parts.append("<h2>Requirements</h2><ul>")
    parts += [
        f"<li><b>{_html.escape(r['name'])}</b>: <code>{_html.escape(r['formula'])}</code></li>"
        for r in campaign.get("requirements", [])
    ]
    parts.append("</ul><h2>Distributions</h2>")
    parts.append(_histograms(columns, outputs))
    if params and outputs:
        sens = sensitivity(columns, params, outputs)
        parts.append("<h2>Sensitivity (Spearman rank correlation)</h2>")
        parts.append(_heatmap(sens, params, outputs))
        srows = [{"parameter": p, **{o: sens[p, o] for o in outputs}} for p in params]
        parts.append(_table(srows, ["parameter", *outputs]))
    k = max(int(campaign.get("keep_worst", 5)), 5)
    worst = worst_runs(rows, k)
    for w in worst:
        w["score"] = score(w)
    parts.append("<h2>Worst runs</h2>")
    cols = ["run_id", "seed", "score", "passed", *robs, *metrics[:2], *params, "error"]
    parts.append(_table(worst, [c for c in cols if any(c in w for w in worst)]))
    for q in reqs:
        most = sorted(rows, key=lambda r, q=q: _key(r.get(f"rob.{q}")))[:5]
        parts.append(f"<h3>Most violated: {_html.escape(q)}</h3>")
        parts.append(_table(most, ["run_id", f"rob.{q}", *params]))
    parts.append(_trajectories(store, worst))
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;"
        "font-size:12px;margin:8px 0}td,th{border:1px solid #ccc;padding:2px 6px}"
        "img{max-width:100%}"
    )
    doc = (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{_html.escape(campaign['name'])}"
        f"</title><style>{style}</style></head><body>{''.join(parts)}</body></html>"
    )
    path = Path(html) if html is not None else Path(folder) / "report.html"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(doc, encoding="utf-8")
    os.replace(tmp, path)
    return path


def _key(v: Any) -> float:
    return math.inf if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def _trajectories(store: CampaignStore, worst: list[dict]) -> str:
    from gnc.rt.runlog import RunLog
    from gnc.sim.plots import trajectory_figure

    out = ["<h2>Worst runs' trajectories</h2>"]
    found = 0
    for w in worst:
        path = store.log_path(int(w["run_id"]))
        if not path.exists():
            continue
        log = RunLog.load(path)
        fig = trajectory_figure(log, log.meta)
        fig.suptitle(f"run {w['run_id']} (score {w['score']:+.3g})")
        out.append(_png(fig))
        found += 1
    if not found:
        out.append("<p>No run logs kept (gnc campaign run --logs worst keeps them).</p>")
    return "".join(out)
