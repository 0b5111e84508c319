"""A trial's record in the study (issue 30): one user attribute ``result`` holding its
metrics, diverged fractions, constraint violations and duration, written once instead of
four attributes; a study written in the old four-attribute form still resumes, and its
outputs are those of a study written in the new form."""

from __future__ import annotations

import csv
import math

import optuna
import pandas as pd

from smcsq.studies import tune as tune_mod

from .test_tune import tune, tune_file

LABEL = "squaring/total/control_effort/p95"
OBJECTIVE = "objective:squaring/cart3_pos/rms_error/p95"


def _trials(folder):
    storage = f"sqlite:///{folder / 'study.db'}"
    return optuna.load_study(study_name="small", storage=storage).get_trials()


def _old_form(monkeypatch):
    """Trials record themselves as before issue 30: four attributes, one write each."""
    original = optuna.trial.Trial.set_user_attr

    def four_writes(self, key, value):
        if key == tune_mod.RESULT_ATTR:
            for k in tune_mod.RESULT_KEYS:
                original(self, k, value[k])
        else:
            original(self, key, value)

    monkeypatch.setattr(optuna.trial.Trial, "set_user_attr", four_writes)


def _without_durations(path):
    """trials.csv's rows as written (strings, not parsed numbers), less duration_s."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    k = rows[0].index("duration_s")
    return [r[:k] + r[k + 1:] for r in rows]


def test_the_batched_record_round_trips(tmp_path):
    path = tune_file(tmp_path, trials=4)
    tune(str(path), "--out", str(tmp_path / "out"), "--jobs", "1")
    folder = tmp_path / "out" / "small"
    with open(folder / "trials.csv", newline="") as fh:
        table = list(csv.DictReader(fh))  # parsed here with float(): exact
    trials = _trials(folder)
    assert len(trials) == 4 and all(t.state.name == "COMPLETE" for t in trials)
    base = float(table[0][f"constraint:{LABEL}"])  # trial 0 is the base design
    for t, row in zip(trials, table, strict=True):
        record = t.user_attrs[tune_mod.RESULT_ATTR]
        assert set(record) == set(tune_mod.RESULT_KEYS)
        assert not set(tune_mod.RESULT_KEYS) & set(t.user_attrs)  # no separate copies
        assert tune_mod.recorded(t) == record
        # What trials.csv says is what the record holds, to the last bit.
        assert float(row["duration_s"]) == record["duration_s"] > 0
        assert float(row[f"constraint:{LABEL}"]) == record["metrics"][LABEL]
        assert float(row["diverged:squaring"]) == record["diverged"]["squaring"]
        assert float(row[OBJECTIVE]) == t.values[0]
        # The constraint the sampler sees: the metric against the base design's value.
        violation = record["metrics"][LABEL] - base - tune_mod.REL_TOL * abs(base)
        assert record["constraints"][0] == violation
        assert (row["feasible"] == "1") == all(v <= 0 for v in record["constraints"])


def test_a_study_written_in_the_old_form_resumes(tmp_path, monkeypatch):
    """Three trials recorded the old way, resumed to five by this code; the same study
    recorded the new way throughout gives the same trials.csv (but for the durations)
    and the same best.yaml, byte for byte."""
    path = tune_file(tmp_path, trials=3)
    old, new = tmp_path / "old", tmp_path / "new"
    with monkeypatch.context() as m:
        _old_form(m)
        tune(str(path), "--out", str(old), "--jobs", "1", "--no-plots")
    tune(str(path), "--out", str(new), "--jobs", "1", "--no-plots")
    for out in (old, new):
        tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots", "--resume",
             "--trials", "5")
    stored = _trials(old / "small")
    assert [tune_mod.RESULT_ATTR in t.user_attrs for t in stored] == [False] * 3 + [True] * 2
    assert all(set(tune_mod.RESULT_KEYS) <= set(t.user_attrs) for t in stored[:3])
    assert all(tune_mod.recorded(t)["metrics"][LABEL] > 0 for t in stored)
    tables = [pd.read_csv(out / "small" / "trials.csv") for out in (old, new)]
    assert len(tables[0]) == 5 and (tables[0]["state"] == "COMPLETE").all()
    assert all(math.isfinite(d) and d > 0 for d in tables[0]["duration_s"])
    texts = [_without_durations(out / "small" / "trials.csv") for out in (old, new)]
    assert texts[0] == texts[1]
    assert ((old / "small" / "best.yaml").read_bytes()
            == (new / "small" / "best.yaml").read_bytes())
