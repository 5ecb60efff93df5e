"""``falcon tune``: the search finds a known optimum, drops what loses success, resumes, and ``--write`` round-trips."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from cli_helpers import run_ok

from checkpoints import bundled, load_policy
from falcon_cli.bench.frontier import Point
from falcon_cli.eval_command import EvalOptions, tuned_defaults
from falcon_cli.tune.paired import paired_check, sign_test_p
from falcon_cli.tune.search import SearchSettings, best_record, open_study, run_search, trial_records

STEPS = (1, 2, 3, 4, 6, 8, 12, 16)


class Synthetic:
    """A success model with a known optimum: DDIM at T_a 8 succeeds on every seed from 4 steps up, and on every
    other seed below; compute per env step = steps / 8. The fastest configuration that keeps success: DDIM-4."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, int]] = []

    def __call__(self, point: Point, seeds: list[int]) -> tuple[list[bool], dict]:
        self.calls.append((point.label, len(seeds)))
        ok = [point.steps >= 4 or s % 2 == 0 for s in seeds]
        rate = sum(ok) / len(ok)
        summary = {"success_rate": rate, "success_ci95": [rate, rate], "nfe_per_step": point.steps / 8}
        summary.update(policy_ms_per_step=point.steps * 1.5, nfe_mean=float(point.steps), latency_ms_p50=1.0)
        return ok, summary


def propose(trial) -> Point:
    return Point("plain", "ddim", trial.suggest_categorical("steps", STEPS), 8)


def _search(tmp_path: Path, trials: int, evaluate, known=({"steps": 16},)):
    settings = SearchSettings(objective="nfe", rungs=(4, 12, 40), trials=trials)
    study = open_study(tmp_path / "study.db", "synthetic", settings, list(known))
    run_search(study, settings, Point("plain", "ddim", 16, 8), propose, evaluate)
    return study


def test_the_search_finds_the_known_optimum_and_drops_what_loses_success(tmp_path):
    study = _search(tmp_path, 30, Synthetic())
    records = trial_records(study)
    best = best_record(records)
    assert best["label"] == "ddim-4 plain, T_a 8" and best["value"] == 0.5
    verdicts = {r["label"]: r["verdict"] for r in records}
    assert all(verdicts[f"ddim-{n} plain, T_a 8"] == "worse" for n in (1, 2, 3) if f"ddim-{n} plain, T_a 8" in verdicts)
    assert "worse" in verdicts.values()  # the constraint dropped a faster configuration that loses success
    assert best["last_rung"]["paired"]["losses"] == 0 and best["last_rung"]["seeds"] == 40


def test_what_fails_only_the_last_rung_does_not_crowd_out_the_winner(tmp_path):
    class LateFailures(Synthetic):
        """Below 4 steps: success on the first 12 seeds (the early rungs), failure on every seed after."""

        def __call__(self, point, seeds):
            ok, summary = super().__call__(point, seeds)
            ok = [point.steps >= 4 or s < 12 for s in seeds]
            return ok, {**summary, "success_rate": sum(ok) / len(ok)}

    known = [{"steps": n} for n in (16, 1, 2, 3, 4, 8)]  # the reference, three fast late failures, the optimum, 8
    settings = SearchSettings(objective="nfe", rungs=(4, 12, 40), trials=6, seed=0)
    study = open_study(tmp_path / "study.db", "late", settings, known)
    run_search(study, settings, Point("plain", "ddim", 16, 8), propose, LateFailures())
    records = {r["label"]: r for r in trial_records(study)}
    assert [records[f"ddim-{n} plain, T_a 8"]["verdict"] for n in (1, 2, 3)] == ["worse"] * 3  # at the last rung
    assert all(records[f"ddim-{n} plain, T_a 8"]["rungs_run"] == 3 for n in (1, 2, 3))
    assert best_record(list(records.values()))["label"] == "ddim-4 plain, T_a 8"  # halving would have dropped it
    eight = records["ddim-8 plain, T_a 8"]
    assert eight["verdict"] == "slower" and eight["rungs_run"] == 1  # no faster than the incumbent DDIM-4: stopped


def test_a_study_resumes_after_an_interruption_without_rerunning_finished_trials(tmp_path):
    class Interrupted(Synthetic):
        def __call__(self, point, seeds):
            if len(self.calls) == 6:
                raise KeyboardInterrupt  # Ctrl-C in the middle of a trial
            return super().__call__(point, seeds)

    first = Interrupted()
    with pytest.raises(KeyboardInterrupt):
        _search(tmp_path, 20, first)
    before = [(t.number, t.state.name, t.value, t.params) for t in open_study_trials(tmp_path)]
    stopped = [b for b in before if b[1] == "FAIL"]
    assert len(stopped) == 1  # Optuna marks the trial Ctrl-C stopped as failed
    again = Synthetic()
    study = _search(tmp_path, 5, again)
    for number, state, value, _ in before:  # finished trials are kept as they were
        if state in ("COMPLETE", "PRUNED"):
            assert study.trials[number].state.name == state and study.trials[number].value == value
    assert len(study.trials) == len(before) + 5
    rerun = [t for t in study.trials[len(before) :] if t.params == stopped[0][3]]
    assert len(rerun) == 1 and rerun[0].state.name in ("COMPLETE", "PRUNED")  # the stopped one ran again, once
    assert again.calls[0][0] == "ddim-16 plain, T_a 8"  # the reference, then the stopped trial first


def open_study_trials(tmp_path: Path):
    import optuna

    return optuna.load_study(study_name="synthetic", storage=f"sqlite:///{tmp_path / 'study.db'}").trials


def test_the_paired_constraint():
    assert sign_test_p(0, 3) == 1.0 and sign_test_p(4, 0) == pytest.approx(1 / 16)
    ref = [True] * 50
    assert paired_check([True] * 49 + [False], ref, final=True).ok  # one seed lost: 2 points, kept
    assert not paired_check([True] * 48 + [False] * 2, ref, final=True).ok  # two lost: 4 points, dropped
    assert not paired_check([False] * 5 + [True] * 45, ref).ok  # five losses, no win: worse (p = 1/32)
    with pytest.raises(ValueError, match="same non-empty seeds"):
        paired_check([True], [True, False])


def test_tune_smoke_resumes_writes_the_winner_and_eval_runs_it(tmp_path):
    ckpt = tmp_path / "pusht"
    shutil.copytree(bundled("pusht"), ckpt)
    out = tmp_path / "tune"
    args = ["tune", "pusht", "--ckpt", str(ckpt), "--smoke", "--out", str(out)]
    result = run_ok(args)
    assert "configurations that keep the reference's success" in result.output
    summary = json.loads((out / "tune.json").read_text())
    assert summary["seeds"] == [200000, 200001] and summary["reference"]["label"] == "ddpm-10 plain, T_a 8"
    assert len(summary["trials"]) == 3 and (out / "tune.png").stat().st_size > 0
    run_ok([*args, "--write"])  # the same study, resumed: three more trials, then the winner is written
    summary = json.loads((out / "tune.json").read_text())
    assert [t["number"] for t in summary["trials"]] == list(range(6))
    best = summary["best"]["point"]
    policy = load_policy(ckpt)  # --write round-trips through the loader
    tuning = policy.config["tuning"]
    assert {k: tuning["best"][k] for k in ("solver", "steps", "action_steps", "falcon")} == {
        k: best[k] for k in ("solver", "steps", "action_steps", "falcon")
    }
    assert tuning["seeds"] == [200000, 200001] and tuning["command"].startswith("falcon tune pusht")
    if best["falcon"]:
        assert policy.config["falcon"][best["solver"]] == best["falcon"]
    opts = tuned_defaults(EvalOptions(), policy)
    assert (opts.solver, opts.steps, opts.action_steps, opts.falcon, opts.warm_start) == (
        best["solver"], best["steps"], best["action_steps"], best["falcon"] is not None,
        (best["warm"] or {}).get("steps"),
    )  # fmt: skip


def test_tune_refuses_test_seeds_and_bad_options(tmp_path):
    from typer.testing import CliRunner

    from falcon_cli.main import app

    for args, words in (
        (["--seed", "100000"], "greater than or equal to 200000"),
        (["--reference", "ddpm"], "--reference must be SOLVER-STEPS"),
        (["--rungs", "5,3"], "--rungs must be increasing"),
        (["--objective", "time"], "--objective must be wall or nfe"),
    ):
        result = CliRunner().invoke(app, ["tune", "pusht", "--out", str(tmp_path), *args])
        assert result.exit_code == 2 and "Traceback" not in result.output, result.output
        assert words in " ".join(result.output.replace("│", " ").split()), result.output


def test_the_space_names_the_warm_start_and_round_trips_it():
    """Without Falcon a trial is plain or the chunk warm start (K below the solver's steps); ``params_of`` names a
    warm start so that ``suggest`` gives it back (how the enqueued warm starts enter a study)."""
    optuna = pytest.importorskip("optuna")
    from falcon_cli.tune.space import params_of, suggest

    warm = Point("warm start", "ddim", 16, 8, warm={"steps": 4, "source": "chunk"})
    rec = {s: {"epsilon": 0.05, "delta": 0.1, "kappa": 1.0, "dist": "rms"} for s in ("ddpm", "ddim", "dpmsolver++")}
    assert suggest(optuna.trial.FixedTrial(params_of(warm)), rec, 8, 100) == warm
    whole = {"solver": "ddim", "steps_ddim": 8, "action_steps": 8, "falcon": False, "warm_start": 8}
    assert suggest(optuna.trial.FixedTrial(whole), rec, 8, 100) == Point("plain", "ddim", 8, 8)  # K = steps: plain


def test_the_survivors_table_shows_a_repeated_configuration_once_with_its_count():
    from falcon_cli.tune.report import survivors_table

    def rec(number, label, value):
        summary = {"success_rate": 0.9, "success_ci95": [0.8, 0.95], "nfe_per_step": value, "policy_ms_per_step": value}
        rung = {"summary": summary, "paired": {"wins": 1, "losses": 0}}
        return {"number": number, "label": label, "verdict": "kept", "value": value, "last_rung": rung}

    records = [rec(0, "ref", 50.0), rec(3, "ddim-3 warm start 2", 1.0), rec(7, "ddim-4 plain", 2.0)]
    records += [rec(n, "ddim-3 warm start 2", 1.0) for n in (9, 12)] + [rec(5, "x", 3.0) | {"verdict": "worse"}]
    reference = {"label": "ddpm-100 plain", "summary": records[0]["last_rung"]["summary"]}
    table = survivors_table(records, reference, records[1], "nfe")
    cols = {c.header: list(c._cells) for c in table.columns}
    assert cols["trial"] == ["ref", "3", "7", "0"] and cols["trials"] == ["", "3", "1", "1"]
    assert cols["configuration"][1] == "[bold]ddim-3 warm start 2[/]" and cols["speedup"][1] == "50.00x"
