"""Monte Carlo campaigns of the corner model, one job per module:

- :mod:`.spec`: the campaign file (YAML schema, ``extends``, validation, one-line errors) -> :class:`Campaign`;
- :mod:`.design`: the sampled design (``scipy.stats.qmc`` / SALib), ``design.csv``;
- :mod:`.executor`: the one executor (local pool, in-process, Dask) every parallel step uses;
- :mod:`.jobs`: typed job records (chunk, road), the bag plan, what a resumed campaign still has to run;
- :mod:`.execution`: one job simulated (``run_batch``, faults kept); :mod:`.roundtrip`: its bags written and
  read back for their metrics;
- :mod:`.run`: :func:`run_campaign` over them (resumable);
- :mod:`.collect`: bags -> metrics rows -> ``metrics.csv``.
"""

from .collect import MetricsResult, collect_metrics, load_dir_campaign, read_metrics_csv, read_run
from .design import design_matrix, unit_design
from .executor import executor
from .jobs import Failure, Job, JobReport, bag_finished
from .run import CampaignResult, run_campaign, run_job
from .spec import (
    DEFAULT_CHANNELS,
    TIME_HISTORY_CHANNELS,
    Campaign,
    CampaignError,
    Distribution,
    check_output_dir,
    default_parameters,
    load_campaign,
    run_id,
)

__all__ = [
    "DEFAULT_CHANNELS", "TIME_HISTORY_CHANNELS", "Campaign", "CampaignError", "CampaignResult", "Distribution",
    "Failure", "Job", "JobReport", "MetricsResult", "bag_finished", "check_output_dir", "collect_metrics",
    "default_parameters", "design_matrix", "executor", "load_campaign", "load_dir_campaign", "read_metrics_csv",
    "read_run", "run_campaign", "run_id", "run_job", "unit_design",
]
