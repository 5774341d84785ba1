"""scripts/decision_tables.py: each option's overrides compose a config that carries the option
(and nothing else changes), and the decisions page's blocks are what the renderers make of the
committed artefacts (docs/runs/decisions)."""

import json
from pathlib import Path

import pytest
from script_modules import load_script

from skillprior.learn.priors import PriorSpec

decision_tables = load_script("decision_tables")
ROOT = Path(__file__).resolve().parents[1]
ARCHIVE = ROOT / decision_tables.OUT


def _composed(run, experiment="feature_selection", parts="oracle"):
    from omegaconf import OmegaConf

    cfg = decision_tables.compose(decision_tables.experiment_overrides(run, experiment, parts,
                                                                       "/data"))
    config = OmegaConf.to_container(cfg, resolve=True)
    config.pop("sweep_id")  # the clock's (a -m sweep's folder name)
    return config


def _differences(a, b, prefix=""):
    """The dotted keys where two nested mappings differ."""
    if not (isinstance(a, dict) and isinstance(b, dict)):
        return [] if a == b else [prefix.rstrip(".")]
    return [d for k in sorted(set(a) | set(b))
            for d in _differences(a.get(k), b.get(k), f"{prefix}{k}.")]


EXPECTED = {  # run → the keys its overrides must change (and no other)
    **{f"scaling-{s}": ["ssvs.scaling"] for s in ("centimetre", "column", "component", "raw")},
    **{f"ridge-{r}": ["priors.meta.ridge", "priors.meta_calibrated.ridge"]
       for r in ("0", "0.001", "0.1", "1")},
    "training_set-all": ["priors.meta.training_set", "priors.meta_calibrated.training_set"],
}


@pytest.mark.parametrize("experiment", decision_tables.EXPERIMENTS)
def test_each_option_composes_a_valid_config_that_changes_only_its_own_keys(experiment):
    default = _composed(decision_tables.DEFAULT, experiment)
    # the main job's settings: its experiment config, as the pipeline composes it
    assert default["seed"] == 0 and default["parts"] == "oracle" and not default["progress"]
    assert default["data_dir"] == "/data" and default["ssvs"]["scaling"] == "physical"
    assert default["priors"]["meta"]["calibration"] == "none"
    assert default["priors"]["meta_calibrated"]["calibration"] == "base_rate"
    assert set(decision_tables.RUNS) == {decision_tables.DEFAULT, *EXPECTED}
    for run, keys in EXPECTED.items():
        cfg = _composed(run, experiment)
        assert _differences(default, cfg) == keys, run
        for name, prior in cfg["priors"].items():  # every prior still a valid spec
            spec = PriorSpec.from_config(prior)
            if run.startswith("ridge-") and name in decision_tables.META_PRIORS:
                assert spec.ridge == float(run.removeprefix("ridge-"))
            if run == "training_set-all" and spec.kind == "meta":
                assert spec.training_set == "all"
        option = run.split("-", 1)[1]
        if run.startswith("scaling-"):
            assert cfg["ssvs"]["scaling"] == option


def test_every_decision_names_known_runs_and_an_unknown_run_is_refused():
    for decision, options in decision_tables.DECISIONS.items():
        assert all(run in decision_tables.RUNS for _, run in options), decision
        # the default option is measured by the default run
        assert dict(options)[decision_tables.DEFAULT_OPTION[decision]] == \
            decision_tables.DEFAULT, decision
    with pytest.raises(ValueError, match="unknown run 'ridge-7'"):
        decision_tables.experiment_overrides("ridge-7", "feature_selection", "oracle", "/d")


def _block(text, name):
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    assert text.count(begin) == 1 and text.count(end) == 1, name
    return text.split(begin)[1].split(end)[0].strip("\n")


def test_the_page_holds_what_the_renderers_make_of_the_committed_artefacts():
    assert decision_tables.DOC_BLOCKS
    for page, name, render, archive in decision_tables.DOC_BLOCKS:
        text = (ROOT / page).read_text(encoding="utf-8")
        assert _block(text, name) == render(ROOT / archive).strip("\n"), (page, name)


def test_replace_block_rewrites_only_the_block():
    text = "a\n<!-- t:begin -->\nold\n<!-- t:end -->\nb\n"
    assert decision_tables.replace_block(text, "t", "new\n") == \
        "a\n<!-- t:begin -->\nnew\n<!-- t:end -->\nb\n"
    with pytest.raises(ValueError, match="exactly one"):
        decision_tables.replace_block("no block", "t", "x")


def test_the_default_run_is_the_main_jobs_run():
    """The committed default option's figures equal the main job's committed results (the
    same task files and settings, computed by another command): the tables' default rows are
    the README's figures."""
    default = json.loads((ARCHIVE / "default.json").read_text())
    main = json.loads((ROOT / "docs/runs/main_job/metrics.json").read_text())["results"]
    for key, summary in default["results"].items():
        for prior, figures in summary.items():
            if prior != "world":  # a new main job's archive needs new tables
                assert figures == main[key][prior], (
                    f"{key} {prior}: docs/runs/decisions/default.json differs from "
                    "docs/runs/main_job; rerun scripts/decision_tables.py --force --docs")


def test_selecting_nothing_scores_the_same_under_every_option():
    """The tables quote one accuracy of selecting nothing: the options change no split."""
    default = json.loads((ARCHIVE / "default.json").read_text())
    for run in decision_tables.RUNS:
        data = json.loads((ARCHIVE / f"{run}.json").read_text())
        for key in (f"feature_selection/{p}" for p in decision_tables.PARTS):
            for prior, figures in data["results"][key].items():
                if prior != "world":
                    assert figures["accuracy_none"] == \
                        default["results"][key]["meta"]["accuracy_none"], (run, key, prior)
