"""``falcon tune``: the search finds a known optimum, drops what loses success, resumes, and ``--write`` round-trips."""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict
from pathlib import Path

import pytest
from cli_helpers import run_ok

from checkpoints import bundled, load_policy
from falcon_cli.bench.frontier import Point
from falcon_cli.eval_command import EvalOptions, tuned_defaults
from falcon_cli.tune.paired import paired_check, sign_test_p
from falcon_cli.tune.search import (
    REPEATS_IN_A_ROW,
    SearchSettings,
    best_record,
    open_study,
    run_search,
    trial_records,
)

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


def _search(tmp_path: Path, trials: int, evaluate, known=({"steps": 16},), runs: list | None = None):
    settings = SearchSettings(objective="nfe", rungs=(4, 12, 40), trials=trials)
    study = open_study(tmp_path / "study.db", "synthetic", settings, list(known))
    this_run = run_search(study, settings, Point("plain", "ddim", 16, 8), propose, evaluate)
    if runs is not None:
        runs.append(this_run)
    return study


def judged(study) -> list:
    """The trials that ran a configuration (a repeat is told failed with ``repeat_of``)."""
    return [t for t in study.trials if "repeat_of" not in t.user_attrs]


def test_the_search_finds_the_known_optimum_and_drops_what_loses_success(tmp_path):
    runs: list[dict] = []
    study = _search(tmp_path, 30, Synthetic(), runs=runs)
    # 8 configurations in the space: each runs once, then the sampler's repeats end the search, not the 30 trials
    assert runs[0]["configurations"] == 8 and runs[0]["stopped"] == "repeats"
    assert runs[0]["repeats"] >= REPEATS_IN_A_ROW and len(study.trials) == 8 + runs[0]["repeats"]
    records = trial_records(study)
    assert sorted(r["label"] for r in records) == sorted(f"ddim-{n} plain, T_a 8" for n in STEPS)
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


def test_a_study_resumes_after_an_interruption_without_rerunning_finished_trials(tmp_path, capfd):
    class Interrupted(Synthetic):
        def __call__(self, point, seeds):
            if len(self.calls) == 6:
                raise KeyboardInterrupt  # Ctrl-C in the middle of a trial
            return super().__call__(point, seeds)

    first = Interrupted()
    with pytest.raises(KeyboardInterrupt):
        _search(tmp_path, 20, first)
    assert "KeyboardInterrupt" not in capfd.readouterr().err  # nothing from Optuna: the CLI's one line says it
    trials = open_study_trials(tmp_path)
    before = [(t.number, t.state.name, t.value, t.params) for t in trials if "repeat_of" not in t.user_attrs]
    stopped = [b for b in before if b[1] == "FAIL"]
    assert len(stopped) == 1  # the trial Ctrl-C stopped is told failed
    again, runs = Synthetic(), []
    study = _search(tmp_path, 3, again, runs=runs)
    for number, state, value, _ in before:  # finished trials are kept as they were
        if state in ("COMPLETE", "PRUNED"):
            assert study.trials[number].state.name == state and study.trials[number].value == value
    assert runs[0]["configurations"] == 3 and len(judged(study)) == len(before) + 3
    rerun = [t for t in judged(study)[len(before) :] if t.params == stopped[0][3]]
    assert len(rerun) == 1 and rerun[0].state.name in ("COMPLETE", "PRUNED")  # the stopped one ran again, once
    assert again.calls[0][0] == f"ddim-{stopped[0][3]['steps']} plain, T_a 8"  # the stopped trial runs first


def test_a_repeated_configuration_is_not_rerun_not_counted_and_not_taught_to_the_sampler(tmp_path):
    samplers: list[str] = []

    def same(trial) -> Point:  # a space that holds DDIM-8 and nothing else
        samplers.append(type(trial.study.sampler).__name__)
        return Point("plain", "ddim", trial.suggest_categorical("steps", (8,)), 8)

    evaluate, settings = Synthetic(), SearchSettings(objective="nfe", rungs=(4, 12, 40), trials=5)
    study = open_study(tmp_path / "study.db", "same", settings, [])
    this_run = run_search(study, settings, Point("plain", "ddim", 16, 8), same, evaluate)
    assert this_run == {"configurations": 1, "at_random": 0, "repeats": REPEATS_IN_A_ROW, "stopped": "repeats"}
    # TPE proposes the first two; after a repeat the next proposal is drawn at random, not asked of TPE again
    assert samplers[:2] == ["TPESampler"] * 2 and set(samplers[2:]) == {"RandomSampler"}
    assert type(study.sampler).__name__ == "TPESampler"  # restored
    assert evaluate.calls == [("ddim-8 plain, T_a 8", 4), ("ddim-16 plain, T_a 8", 4)] + [
        ("ddim-8 plain, T_a 8", 12), ("ddim-16 plain, T_a 8", 12), ("ddim-8 plain, T_a 8", 40),
        ("ddim-16 plain, T_a 8", 40),
    ]  # fmt: skip
    first, *repeats = study.trials
    assert first.state.name == "COMPLETE" and [r["label"] for r in trial_records(study)] == ["ddim-8 plain, T_a 8"]
    assert all(t.state.name == "FAIL" and t.user_attrs["repeat_of"] == first.number for t in repeats)
    study = open_study(tmp_path / "study.db", "same", settings, [])  # resume: a repeat is not a trial to run again
    assert not study.get_trials(states=(optuna_state().WAITING,))


def optuna_state():
    import optuna

    return optuna.trial.TrialState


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


def _kept(number: int, point: Point, value: float, reuse: float | None, seeds: int = 10) -> dict:
    summary = {"success_rate": 1.0, "policy_ms_per_step": value, "nfe_per_step": float(point.steps)}
    if reuse is not None:
        summary["reuse_rate"] = reuse
    rung = {"seeds": seeds, "summary": summary, "paired": {"wins": 0, "losses": 0}}
    return {"number": number, "label": point.label, "point": asdict(point), "verdict": "kept", "value": value,
            "last_rung": rung}  # fmt: skip


def test_the_final_folds_inert_falcon_into_plain_and_remeasures_the_near_ties_interleaved():
    """Lift, 2026-12-22: a DDIM-2 Falcon that reused nothing beat plain DDIM-2 by wall-clock noise. The final runs
    the near-ties again in rotated blocks and names plain DDIM-2; a candidate that loses seeds there is dropped."""
    from falcon_cli.tune.final import finalists, run_final, winner_record

    falcon = Point("Falcon", "ddim", 2, 8, {"epsilon": 0.54}, setting="tuned")
    plain2, plain3 = Point("plain", "ddim", 2, 8), Point("plain", "ddim", 3, 8)
    warm = Point("warm start", "ddim", 4, 8, warm={"steps": 2, "source": "chunk"})
    records = [_kept(5, falcon, 4.2, 0.0), _kept(1, plain2, 4.9, None), _kept(7, warm, 4.5, None)]
    records += [_kept(2, plain3, 4.4, None), _kept(3, Point("plain", "ddim", 8, 8), 9.0, None)]
    records.append(
        _kept(9, Point("Falcon", "ddim", 3, 8, {"epsilon": 0.1}, setting="tuned"), 4.3, 0.3) | {"verdict": "worse"}
    )
    cands = finalists(records)
    assert [(p.label, r["number"]) for p, r in cands] == [
        ("ddim-2 plain, T_a 8", 5),
        ("ddim-3 plain, T_a 8", 2),
        ("ddim-4 warm start 2, T_a 8", 7),
    ]  # fmt: skip  (plain DDIM-2 once, from the faster repeat; DDIM-8 is no near-tie; a dropped trial never is)
    calls = []
    ms = {"ddim-2 plain, T_a 8": 4.0, "ddim-3 plain, T_a 8": 5.0, "ddim-4 warm start 2, T_a 8": 3.0}

    def evaluate(point, seeds):
        calls.append((point.label, tuple(seeds)))
        ok = [not (point.warm and s % 4 == 0) for s in seeds]  # the warm start loses every fourth seed
        return ok, {"success_rate": sum(ok) / len(ok), "policy_ms_per_step": ms[point.label], "reuse_rate": 0.0}

    seeds = list(range(10))
    final = run_final(cands, seeds, [True] * 10, evaluate, "policy_ms_per_step", blocks=5)
    blocks = [c for c in calls if len(c[1]) == 2]
    assert [c[1] for c in blocks[::3]] == [(0, 1), (2, 3), (4, 5), (6, 7), (8, 9)]  # every block, all three
    assert [c[0][5] for c in blocks[:6]] == ["2", "3", "4", "3", "4", "2"]  # the order rotates per block
    assert [f["label"] for f in final] == ["ddim-2 plain, T_a 8", "ddim-3 plain, T_a 8", "ddim-4 warm start 2, T_a 8"]
    assert final[0]["folded"] and final[0]["from_trial"] == 5 and final[0]["ok"]
    assert not final[2]["ok"] and final[2]["paired"]["losses"] == 3  # fastest, but it lost 3 seeds: not the winner
    best = winner_record(final)
    assert best["point"] == asdict(plain2) and best["last_rung"]["seeds"] == 10 and best["value"] == 4.0


def test_a_single_finalist_the_search_ran_to_the_end_is_not_run_again():
    from falcon_cli.tune.final import finalists, run_final, winner_record

    records = [_kept(0, Point("plain", "ddim", 4, 8), 2.0, None), _kept(1, Point("plain", "ddim", 16, 8), 8.0, None)]

    def evaluate(point, seeds):
        raise AssertionError("nothing should run")

    final = run_final(finalists(records), list(range(10)), [True] * 10, evaluate, "policy_ms_per_step")
    assert len(final) == 1 and not final[0]["remeasured"] and winner_record(final)["label"] == "ddim-4 plain, T_a 8"
    assert finalists([r | {"verdict": "slower"} for r in records]) == [] and winner_record([]) is None
    with pytest.raises(ValueError, match="tie >= 0"):
        finalists(records, tie=-0.1)


def test_writing_the_winner_keeps_the_checkpoint_digest_so_the_study_resumes(tmp_path):
    """``--write`` stores sampler recommendations in config.json; the study's name and the episode log's keys use
    the checkpoint's digest, which must not change with them (else a resumed tune starts anew), and must change
    with the model."""
    from checkpoints import checkpoint_digest
    from falcon_cli.tune.record import write_tuning

    ckpt = tmp_path / "pusht"
    shutil.copytree(bundled("pusht"), ckpt)
    before = checkpoint_digest(ckpt)
    falcon = {"epsilon": 0.3, "delta": 0.1, "k_min": 10, "buffer_size": 20, "kappa": 1.0, "dist": "rms"}
    write_tuning(ckpt, Point("Falcon", "ddim", 4, 8, falcon, setting="tuned"), {"trials": 3})
    assert json.loads((ckpt / "config.json").read_text())["falcon"]["ddim"] == falcon
    assert checkpoint_digest(ckpt) == before
    config = json.loads((ckpt / "config.json").read_text())
    config["horizon"] = config["horizon"] + 1  # the model itself: another checkpoint
    (ckpt / "config.json").write_text(json.dumps(config))
    assert checkpoint_digest(ckpt) != before
