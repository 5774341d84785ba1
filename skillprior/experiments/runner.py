"""What the Hydra entry points do, importable and callable without Hydra.

``run_experiment(cfg, run_dir)`` and ``run_train(cfg, run_dir)`` take a composed config
(``conf/experiment.yaml`` / ``conf/train.yaml``, a DictConfig or a plain mapping) and the run
directory, run (or resume, :func:`skillprior.runs.folders.run_once`) the experiment the
registry names (:mod:`skillprior.experiments.registry`: ``experiment.name`` → run function) and
return the metrics. The thin ``@hydra.main`` apps (:mod:`skillprior.apps.experiment`,
:mod:`skillprior.apps.train`) add Hydra's run directory and print :func:`last_line` — one JSON
object
— as their last stdout line:

* experiments: ``{<prior>: {precision, recall, accuracy, ...} | {rmse_cm, ...}, ...,
  "experiment": name, "run_dir": str, "skipped": bool}`` (the summary: fractions, means over
  skills and repetitions; goal prediction adds ``rmse_cm``); execution:
  ``{"success": {"overall", <skill>: rate}, "tasks", "failures", ..., "experiment", ...}``;
* train: the same with the prior's summary, plus ``"skills": {skill: path of skill.pt}``.
"""

from __future__ import annotations

import logging
import os
import warnings
from collections.abc import Mapping
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from skillprior.experiments.config_files import train_task_files
from skillprior.experiments.registry import get_experiment
from skillprior.learn.priors import PriorSpec, prior_specs
from skillprior.learn.training import train_skills
from skillprior.runs.folders import dumps, run_once, write_json_atomic
from skillprior.runs.paths import use_cache_dir
from skillprior.runs.threads import job_budget, thread_counts
from skillprior.sim.tasks.registry import resolve_config_tasks

log = logging.getLogger(__name__)

# conf/hydra/launcher/{joblib,submitit_local,submitit_slurm}.yaml share their names with the
# launcher plugins' schemas: Hydra 1.3 merges them and warns that this matching is deprecated.
# The files spell out every key, so they also work once the matching is gone; the warning is
# noise. Set here (imported by the entry points and, through them, by every worker process).
warnings.filterwarnings("ignore", message=r"(?s).*validated against ConfigStore schema",
                        category=UserWarning)

RESOLVED_CONFIG = Path(".hydra") / "config.resolved.yaml"


def job_config(cfg) -> dict:
    """The resolved job config as plain containers, without the ``hydra`` node and without
    ``paths`` (``conf/paths/``: where things live, each use already resolved, e.g. ``data_dir``;
    not part of a run's identity)."""
    if not isinstance(cfg, DictConfig):
        cfg = OmegaConf.create(dict(cfg))
    cfg = OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"])  # hydra: not resolvable
    config = OmegaConf.to_container(cfg, resolve=True)
    config.pop("paths", None)
    return config


def chosen_prior(config: dict) -> dict:
    """``config`` with its ``priors`` narrowed to the one chosen by ``prior=<name>`` (the
    ``conf/prior/`` group, null by default: every prior of the experiment)."""
    chosen = config.get("prior")
    if not chosen:
        return config
    name = str(chosen["kind"])
    experiment = config["experiment"]
    if experiment["name"] == "curriculum":
        if name != "meta":
            raise ValueError(f"prior={name}: the curriculum grows the meta prior; it has no "
                             f"{name} variant (use prior=meta or leave prior out)")
    else:  # the calibrated meta prior keeps its row name (prior=meta_paper: the paper's meta)
        name = PriorSpec.from_config(chosen).row_name
    return {**config, "priors": {name: chosen}, "experiment": {**experiment, "priors": None}}


def _save_resolved(run_dir: Path, config: dict) -> None:
    path = run_dir / RESOLVED_CONFIG
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    OmegaConf.save(OmegaConf.create(config), tmp)
    os.replace(tmp, path)


def _opt_float(x) -> float | None:
    return None if x is None else float(x)


def _with_artefacts(run_dir: Path, result: dict) -> dict:
    """Write the per-trial table and the summary next to metrics.json (listed as artefacts)."""
    from skillprior.reports.results import write_trials_csv

    paths = [write_trials_csv(run_dir / "trials.csv", result["trials"])]
    paths.append(write_json_atomic(run_dir / "summary.json", result["summary"]))
    result = dict(result)
    result["artefacts"] = [*result.get("artefacts", []),
                           *(str(p.relative_to(run_dir)) for p in paths)]
    # the thread pools the run had (a sweep's jobs split the cores: runs.threads)
    result["threads"] = {**thread_counts(), "budget": job_budget()[0],
                         "budget_from": job_budget()[1]}
    return result


def run_experiment(cfg, run_dir: str | os.PathLike) -> tuple[dict, bool]:
    """Run (or resume) the experiment ``cfg.experiment.name`` in ``run_dir``."""
    run_dir = Path(run_dir)
    use_cache_dir(cfg)
    config = chosen_prior(job_config(cfg))
    resolve_config_tasks(config.get("task") or {})  # plug-in tasks known by name from here on
    _save_resolved(run_dir, config)
    name = config["experiment"]["name"]
    run = get_experiment(name)  # skillprior.experiments.registry
    return run_once(run_dir, config, lambda: _with_artefacts(run_dir, run(config, run_dir)), name)


def run_train(cfg, run_dir: str | os.PathLike) -> tuple[dict, bool]:
    """Train every skill of ``cfg.task.tasks`` with ``cfg.prior`` in ``run_dir``."""
    run_dir = Path(run_dir)
    use_cache_dir(cfg)
    config = job_config(cfg)
    resolve_config_tasks(config.get("task") or {})  # plug-in tasks known by name from here on
    _save_resolved(run_dir, config)
    pool_dir = Path(config.get("pool_dir") or config["data_dir"])
    pool = {t: str(pool_dir / f"{t}.h5") for t in config.get("pool_tasks") or []}
    spec = next(iter(prior_specs({"prior": config["prior"]}).values()))
    assert isinstance(spec, PriorSpec)
    files, expected = train_task_files(config)

    def compute() -> dict:
        res = train_skills(files, pool, spec, run_dir,
                           parts=config.get("parts", "oracle"), n_demos=config.get("n_demos"),
                           seed=int(config["seed"]), ssvs=config.get("ssvs"),
                           prior_name=spec.kind, progress=bool(config.get("progress", False)),
                           min_std=float(config.get("min_feature_std", 0.0)),
                           rtol=_opt_float(config.get("pinv_rtol")),
                           expected_skills=expected)
        return _with_artefacts(run_dir, res)

    return run_once(run_dir, config, compute, "train")


def last_line(metrics: Mapping, run_dir, skipped: bool) -> str:
    """The app's last stdout line: the summary plus where it came from (strict JSON)."""
    out = dict(metrics["summary"])
    out.update({"experiment": metrics.get("experiment"), "run_dir": str(run_dir),
                "skipped": bool(skipped)})
    if "skills" in metrics and metrics.get("experiment") == "train":
        out["skills"] = {s: str(Path(run_dir) / p) for s, p in metrics["skills"].items()}
    return dumps(out)
