"""Verification campaigns: one mission scenario over a spread of parameters, sea states,
sensor faults and thruster failures; requirements in Signal Temporal Logic; results in
Parquet; an HTML report (design side: scipy, rtamt, pyarrow, matplotlib, dask).

- `gnc.campaign.spec`: the campaign file (`CampaignSpec`), parameter names and overrides;
- `gnc.campaign.sampling`: grids, distributions, Latin hypercube / Sobol designs, seeds;
- `gnc.campaign.stl`: STL requirements and their robustness (rtamt);
- `gnc.campaign.store`: the resumable results folder (journal, Parquet table, logs);
- `gnc.campaign.runner`: one run's row, the process pool and the Dask cluster;
- `gnc.campaign.report`: the HTML report.
"""

__all__ = ["CampaignSpec", "Requirement", "run_campaign", "write_report"]


def __getattr__(name: str) -> object:
    if name == "CampaignSpec":
        from gnc.campaign.spec import CampaignSpec

        return CampaignSpec
    if name == "Requirement":
        from gnc.campaign.stl import Requirement

        return Requirement
    if name == "run_campaign":
        from gnc.campaign.runner import run_campaign

        return run_campaign
    if name == "write_report":
        from gnc.campaign.report import write_report

        return write_report
    raise AttributeError(name)
