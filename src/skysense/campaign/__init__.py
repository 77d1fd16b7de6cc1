"""Campaigns: many ``skysense run``s (clips x configs x overrides x models x seeds) on Dask.

Python API::

    from skysense.campaign import load_campaign, run_campaign
    camp = load_campaign("ablation.yaml")            # checked and crossed into runs
    result = run_campaign(camp, "runs/ablation")     # local cluster; scheduler="tcp://..."
    result.counts                                    # {'runs': 24, 'ok': 24, 'failed': 0, ...}

The folder holds ``campaign.yaml`` (the resolved campaign), ``runs/NAME/`` (normal run
folders), ``summary.csv`` / ``summary.json`` and ``report.html`` (the comparison page).
"""

from skysense.campaign.driver import CAMPAIGN_FILE, CampaignResult, run_campaign
from skysense.campaign.expand import Campaign, RunSpec, load_campaign
from skysense.campaign.spec import RunOptions
from skysense.campaign.summary import RUNS_DIR, SUMMARY_CSV, SUMMARY_JSON, read_summary

__all__ = [
    "CAMPAIGN_FILE",
    "RUNS_DIR",
    "SUMMARY_CSV",
    "SUMMARY_JSON",
    "Campaign",
    "CampaignResult",
    "RunOptions",
    "RunSpec",
    "load_campaign",
    "read_summary",
    "run_campaign",
]
