"""``falcon bench frontier [ENV ...]``: for the compute a user can afford per env step, which sampler configuration
gives the most success? Every plain solver setting, Falcon at three settings per base solver and the warm start,
on the same seeds, each point placed against the plain frontier.

Compute is counted per env step (network calls / policy steps, and the agent's wall-clock / policy steps), the unit
that compares configurations with different T_a. The plain frontier is the best plain success at no more compute
(a step function); a Falcon or warm-start point is ``above`` it when its success exceeds that by more than the
half-width of the point's 95% Wilson interval, ``below`` when it falls short by more, ``on`` otherwise. Every point
runs on ``--episodes`` seeds (20 draw the frontier); the Falcon and warm-start points on or above it, and the plain
points that make it, then get ``--confirm`` seeds (50), and the verdicts are computed again (and again, up to
``CONFIRM_ROUNDS``, while confirming moves the frontier onto points not yet confirmed). The summary of every
point is committed as ``benchmarks/frontier_<env>.json`` beside its plot; ``BENCHMARKS.md`` renders from it.
"""

from __future__ import annotations

import datetime
import json
import os
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Annotated, Any

import typer

from ..common import falcon_params, load_checked, slug
from ..options import Address, Backend, Protocol, Seed, Threads, Workers
from ..registry import TEST_SEED_START, get_task
from ..runner import RunSpec, run_arm, use_backend
from ..summary import summarize
from ..ui import console, progress_bar
from .arms import SMOKE_EPISODES, SMOKE_HORIZON, smoke_extra
from .report import machine_description
from .run import summary_options, summary_outputs

PLAIN_STEPS = {"ddim": (1, 2, 3, 4, 6, 8, 12, 16), "dpmsolver++": (1, 2, 3, 4, 6, 8, 12, 16), "ddpm": (10, 25, 50, 100)}
FALCON_BASES = (("ddpm", 100), ("ddim", 16), ("dpmsolver++", 16))
SETTINGS = {"recommended": 1.0, "looser": 2.0, "tighter": 0.5}  # epsilon x: looser accepts more reuse
WARM_BASE = ("ddim", 16)
WARM_STEPS = (2, 4, 8)
REPLAN_PLAIN_STEPS = (1, 2, 4, 8)  # plain DDIM at the replanning T_a: separates replanning from the warm start
MEASURES = {"nfe": "nfe_per_step", "wall": "policy_ms_per_step"}
CONFIRM_ROUNDS = 3  # at most: each round confirms the points that make the frontier as it then stands
SMOKE = {
    "plain": {"ddim": (1, 2)}, "bases": (("ddim", 4),), "settings": ("recommended",), "warm": (2,),
    "warm_base": ("ddim", 4),
}  # fmt: skip


def replan_steps(action_steps: int) -> int:
    """T_a of the replanning points: 2 (1 where the checkpoint already executes 2 or fewer).

    >>> replan_steps(8), replan_steps(2)
    (2, 1)
    """
    return 1 if action_steps <= 2 else 2


@dataclass(frozen=True)
class Point:
    """One configuration of the frontier: plain, Falcon or warm start, on a base solver, at a T_a."""

    kind: str  # "plain" | "Falcon" | "warm start"
    solver: str
    steps: int
    action_steps: int
    falcon: dict | None = None
    warm: dict | None = None
    setting: str = ""

    @property
    def label(self) -> str:
        """``DDIM-4 plain, T_a 8``, ``DDPM-100 Falcon recommended (epsilon 0.2), T_a 8``, ``DDIM-16 warm start 2``.

        >>> Point("warm start", "ddim", 16, 2, warm={"steps": 4, "source": "chunk"}).label
        'ddim-16 warm start 4, T_a 2'
        """
        name = f"{self.solver}-{self.steps} {self.kind}"
        if self.falcon is not None:
            name += f" {self.setting} (epsilon {self.falcon['epsilon']:g})"
        if self.warm is not None:
            name += f" {self.warm['steps']}"
        return f"{name}, T_a {self.action_steps}"

    def run_spec(self, env: str, extra: dict) -> RunSpec:
        """The runner's arm for this point (``extra``: the smoke cut and the protocol)."""
        return RunSpec(
            self.solver, self.steps, self.falcon, f"{env} {self.label}", {**extra, "action_steps": self.action_steps},
            self.warm,
        )  # fmt: skip


def parse_variant(text: str) -> dict[str, Any]:
    """A Falcon variant for the frontier: ``KEY=VALUE[,KEY=VALUE]`` over ``FalconConfig``'s fields, ``action_steps``
    and ``base`` (booleans ``true``/``false``, numbers as numbers); a one-line error otherwise.

    >>> parse_variant("max_scored=2,recent_only=true,action_steps=2")
    {'max_scored': 2, 'recent_only': True, 'action_steps': 2}
    >>> parse_variant("base=dpmsolver++-4")
    {'base': ('dpmsolver++', 4)}
    """
    from dataclasses import fields

    from wrappers import FalconConfig

    known = {f.name for f in fields(FalconConfig)} | {"action_steps", "base"}
    out: dict[str, Any] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, eq, raw = item.partition("=")
        if not eq or key not in known:
            raise typer.BadParameter(
                f"--variant takes KEY=VALUE with KEY one of {', '.join(sorted(known))}; got {item!r}"
            )
        raw = raw.strip()
        try:
            out[key] = json.loads(raw.lower() if raw.lower() in ("true", "false") else raw)
        except ValueError:
            out[key] = raw
    if not out:
        raise typer.BadParameter(f"--variant needs at least one KEY=VALUE, got {text!r}")
    if "base" in out:
        out["base"] = parse_base(str(out["base"]))
    return out


def parse_base(text: str) -> tuple[str, int]:
    """``base=SOLVER-STEPS`` of a variant: Falcon on that one base solver instead of on each of ``FALCON_BASES``
    (issue 18's few-step bases, e.g. ``dpmsolver++-4``).

    >>> parse_base("ddim-8"), parse_base("dpmsolver-4")
    (('ddim', 8), ('dpmsolver++', 4))
    """
    from ..common import solver_key

    name, _, steps = text.rpartition("-")
    try:
        key = solver_key(name)
    except typer.BadParameter:
        key = None
    if key is None or not steps.isdigit() or int(steps) < 1:
        raise typer.BadParameter(f"--variant base takes SOLVER-STEPS, e.g. dpmsolver++-4; got {text!r}")
    return key, int(steps)


def parse_bases(text: str) -> tuple[tuple[str, int], ...]:
    """``--bases``: the base solvers Falcon runs on, ``SOLVER-STEPS`` separated by commas (default ``FALCON_BASES``).

    >>> parse_bases("ddim-16, dpmsolver-16")
    (('ddim', 16), ('dpmsolver++', 16))
    """
    bases = tuple(parse_base(t.strip()) for t in text.split(",") if t.strip())
    if not bases:
        raise typer.BadParameter(f"--bases takes SOLVER-STEPS[,SOLVER-STEPS...], e.g. ddim-16; got {text!r}")
    return bases


def variant_points(
    policy: Any, variants: list[dict[str, Any]], bases: tuple[tuple[str, int], ...] = FALCON_BASES
) -> list[Point]:
    """Falcon on each of ``bases`` (or the variant's ``base`` only) with the recommended parameters and one variant's
    changes (issue 18's levers), labelled by the variant; ``action_steps`` in a variant sets the point's T_a."""
    from wrappers import FalconConfig

    points = []
    for variant in variants:
        changes = {k: v for k, v in variant.items() if k not in ("action_steps", "base")}
        ta = int(variant.get("action_steps", policy.action_steps))
        name = ",".join(f"{k}={v}" for k, v in variant.items() if k != "base") or "recommended"
        for solver, n in [variant["base"]] if "base" in variant else bases:
            try:
                params = FalconConfig(**{**falcon_params(policy, solver, {}), **changes}).to_dict()
            except ValueError as e:
                raise typer.BadParameter(f"--variant {name}: {e}") from None
            points.append(Point("Falcon", solver, n, ta, params, setting=name))
    return points


def grid(policy: Any, smoke: bool = False, bases: tuple[tuple[str, int], ...] = FALCON_BASES) -> list[Point]:
    """Every point of one checkpoint's frontier: plain solvers at many steps (and plain DDIM at the replanning T_a),
    Falcon at the recommended, a looser and a tighter epsilon on each of ``bases``, the warm start at 2, 4 and 8 steps
    with the checkpoint's T_a and the replanning one. ``smoke``: a handful, to check the pipeline."""
    ta = policy.action_steps
    replan = replan_steps(ta)
    plain_steps = SMOKE["plain"] if smoke else PLAIN_STEPS
    points = [Point("plain", s, n, ta) for s, steps in plain_steps.items() for n in steps]
    points += [Point("plain", "ddim", n, replan) for n in ((1,) if smoke else REPLAN_PLAIN_STEPS)]
    for solver, n in SMOKE["bases"] if smoke else bases:
        rec = falcon_params(policy, solver, {})
        for setting in SMOKE["settings"] if smoke else SETTINGS:
            params = {**rec, "epsilon": rec["epsilon"] * SETTINGS[setting]}
            points.append(Point("Falcon", solver, n, ta, params, setting=setting))
    base, n = SMOKE["warm_base"] if smoke else WARM_BASE
    for k in SMOKE["warm"] if smoke else WARM_STEPS:
        for a in (ta, replan):
            points.append(Point("warm start", base, n, a, warm={"steps": k, "source": "chunk"}))
    return points


def point_row(point: Point, summary: dict) -> dict:
    """The committed record of one point: its configuration and the measures the tables and verdicts use."""
    keep = ("episodes", "success_rate", "success_ci95", "mean_score", "score_ci95", "nfe_mean", "speedup")
    keep += ("nfe_per_step", "policy_ms_per_step", "latency_ms_p50", "latency_ms_p95", "reuse_rate", "wall_s")
    return {"label": point.label, **asdict(point), "summary": {k: summary[k] for k in keep if k in summary}}


def verdict(success: float, ci95: tuple[float, float], frontier_success: float) -> str:
    """``above`` / ``on`` / ``below`` the plain frontier, by more than the half-width of the point's own 95% CI.

    >>> verdict(0.9, (0.8, 0.96), 0.7), verdict(0.9, (0.8, 0.96), 0.85), verdict(0.5, (0.3, 0.7), 0.9)
    ('above', 'on', 'below')
    """
    half = (ci95[1] - ci95[0]) / 2
    diff = success - frontier_success
    return "above" if diff > half else "below" if diff < -half else "on"


def frontier_success(rows: list[dict], measure: str, compute: float) -> float:
    """The plain frontier at ``compute``: the best plain success with no more compute (0 when none is as cheap)."""
    key = MEASURES[measure]
    plain = [r["summary"] for r in rows if r["kind"] == "plain"]
    return max((s["success_rate"] for s in plain if s[key] <= compute + 1e-12), default=0.0)


def plain_frontier(rows: list[dict], measure: str) -> list[dict]:
    """The plain points that make the frontier (no cheaper-or-equal plain point does as well), cheapest first."""
    key = MEASURES[measure]
    plain = sorted((r for r in rows if r["kind"] == "plain"), key=lambda r: r["summary"][key])
    out, best = [], -1.0
    for r in plain:
        if r["summary"]["success_rate"] > best:
            out.append(r)
            best = r["summary"]["success_rate"]
    return out


def add_verdicts(rows: list[dict]) -> None:
    """Each non-plain row's verdict per measure (``nfe``, ``wall``), and each plain row's place on the frontier."""
    for measure in MEASURES:
        on_frontier = {r["label"] for r in plain_frontier(rows, measure)}
        for r in rows:
            s = r["summary"]
            r.setdefault("verdict", {})
            if r["kind"] == "plain":
                r["verdict"][measure] = "frontier" if r["label"] in on_frontier else "-"
            else:
                ref = frontier_success(rows, measure, s[MEASURES[measure]])
                r["verdict"][measure] = verdict(s["success_rate"], tuple(s["success_ci95"]), ref)


def tally(rows: list[dict], measure: str) -> dict[str, int]:
    """How many Falcon / warm-start points are above, on and below the frontier.

    >>> tally([{"kind": "Falcon", "verdict": {"nfe": "on"}}, {"kind": "plain", "verdict": {"nfe": "-"}}], "nfe")
    {'above': 0, 'on': 1, 'below': 0}
    """
    out = {"above": 0, "on": 0, "below": 0}
    for r in rows:
        if r["kind"] != "plain":
            out[r["verdict"][measure]] += 1
    return out


def to_confirm(rows: list[dict]) -> set[str]:
    """The labels that get the confirmation seeds: non-plain points on or above the frontier (either measure), and
    the plain points that make it."""
    labels = {r["label"] for r in rows if r["kind"] != "plain" and {"on", "above"} & set(r["verdict"].values())}
    for measure in MEASURES:
        labels |= {r["label"] for r in plain_frontier(rows, measure)}
    return labels


def confirmed_rows(rows: list[dict], rerun: Any, rounds: int = CONFIRM_ROUNDS) -> list[dict]:
    """The rows after confirmation: ``rerun(labels)`` gives the confirmation seeds to ``labels`` (``to_confirm``).

    Confirmation can move the frontier (a plain point confirmed lower lets another one make it), so the points that
    make the new frontier get their seeds too, up to ``rounds`` times, until the set stops growing.
    """
    confirmed: set[str] = set()
    for _ in range(rounds):
        more = to_confirm(rows) - confirmed
        if not more:
            break
        confirmed |= more
        rows = rerun(confirmed)
    return rows


def rerun_points(
    env: str, ckpt: Path, points: list[Point], opts: dict, first: list[int], wide: list[int], labels: set[str]
) -> list[dict]:
    """``run_points`` with the ``wide`` seeds for the points in ``labels`` and the ``first`` ones for the others."""
    return run_points(env, ckpt, points, {p.label: wide if p.label in labels else first for p in points}, opts)


def run_points(env: str, ckpt: Path, points: list[Point], seeds_for: dict[str, list[int]], opts: dict) -> list[dict]:
    """Run each point on its seeds (resumable from the env's log) and return the rows with their verdicts."""
    modes = get_task(env).modes
    rows = []
    with progress_bar() as progress:
        for p in points:
            spec = p.run_spec(env, opts["extra"])
            eps = run_arm(
                env, str(ckpt), spec, seeds_for[p.label], opts["workers"], opts["log"], True, None, progress,
                opts["threads"],
            )  # fmt: skip
            rows.append(point_row(p, summarize(eps, p.steps, modes)))
    add_verdicts(rows)
    return rows


def frontier(
    envs: list[str] | None = typer.Argument(None, help="Envs (default: every env with a bundled checkpoint)."),
    episodes: Annotated[int, typer.Option(min=1, help="Seeds per point (enough to draw the frontier).")] = 20,
    confirm: Annotated[
        int, typer.Option(min=0, help="Seeds for the points on or above the frontier and the plain frontier (0: none).")
    ] = 50,
    seed: Seed = TEST_SEED_START,
    protocol: Protocol = "success",
    out: Path = typer.Option(Path("results/frontier"), help="Folder for the episode logs."),
    summaries: Path = typer.Option(
        Path("benchmarks"), help="Folder for frontier_<env>.json and .png (default: committed beside BENCHMARKS.md)."
    ),
    md: Path | None = typer.Option(None, help="Report whose frontier sections to update (default: BENCHMARKS.md)."),
    workers: Workers = 2,
    threads: Threads = None,
    backend: Backend = "local",
    address: Address = None,
    smoke: bool = typer.Option(
        False,
        help=f"A few points, {SMOKE_EPISODES} episodes of {SMOKE_HORIZON} steps ({SMOKE_EPISODES + 1} confirmed), "
        "in one process: "
        "checks the pipeline.",
    ),
    variant: Annotated[
        list[str] | None,
        typer.Option(
            help="More Falcon points, on each base solver: KEY=VALUE,... (e.g. max_scored=2; base=ddim-4: on that "
            "base only). Repeatable."
        ),
    ] = None,
    bases: Annotated[
        str,
        typer.Option(
            help="Base solvers for the Falcon points (the three settings and every --variant without base=): "
            "SOLVER-STEPS,..."
        ),
    ] = ",".join(f"{s}-{n}" for s, n in FALCON_BASES),
) -> None:
    """Success against compute per env step for every plain, Falcon and warm-start configuration; verdicts."""
    use_backend(backend, address, workers, threads)
    from checkpoints import bundled

    from .plots import plot_frontier
    from .report import render_frontiers

    envs, summaries, md = summary_outputs(envs, out, summaries, md, smoke)
    if smoke:
        episodes, confirm, workers, threads = SMOKE_EPISODES, SMOKE_EPISODES + 1, 1, threads or 1
    extra = smoke_extra(SMOKE_HORIZON if smoke else None, protocol)
    variants = [parse_variant(v) for v in variant or []]
    base_list = parse_bases(bases)
    command = " ".join(
        ["falcon bench frontier", *envs, f"--episodes {episodes}", f"--confirm {confirm}", f"--seed {seed}"]
        + ([f"--protocol {protocol}"] if protocol != "success" else [])
        + [f"--variant {v}" for v in variant or []]
        + ([f"--bases {bases}"] if base_list != FALCON_BASES else [])
        + summary_options(out, summaries, md, workers, threads, smoke)
    )
    for env in envs:
        ckpt = bundled(env)
        policy = load_checked(env, ckpt)
        points = grid(policy, smoke, base_list)
        points += [p for p in variant_points(policy, variants, base_list) if p.label not in {q.label for q in points}]
        opts = {"extra": extra, "workers": workers, "threads": threads, "log": out / f"frontier_{slug(env)}.jsonl"}
        first = list(range(seed, seed + episodes))
        rows = run_points(env, ckpt, points, {p.label: first for p in points}, opts)
        if confirm > episodes:
            wide = list(range(seed, seed + confirm))
            rows = confirmed_rows(rows, partial(rerun_points, env, ckpt, points, opts, first, wide))
        summary = {
            "env": env,
            "checkpoint": str(ckpt),
            "command": command,
            "date": datetime.date.today().isoformat(),
            "machine": machine_description(),
            "protocol": protocol,
            "action_steps": policy.action_steps,
            "seeds": {"first": seed, "episodes": episodes, "confirm": confirm},
            "smoke": smoke,
            "rows": rows,
            "tally": {m: tally(rows, m) for m in MEASURES},
            "episode_seconds": sum(r["summary"]["wall_s"] for r in rows),  # the run's cost, summed over episodes
        }
        path = summaries / f"frontier_{slug(env)}.json"
        path.write_text(json.dumps(summary, indent=1) + "\n")
        plot_frontier(path.with_suffix(".png"), summary)
        assets = Path(os.path.relpath(summaries.resolve(), md.parent.resolve())).as_posix() + "/"  # links from md
        text = md.read_text() if md.exists() else "# Falcon benchmarks\n"
        md.write_text(render_frontiers(text, summaries, assets))
        t = summary["tally"]
        console.print(
            f"{env}: Falcon / warm-start points above / on / below the plain frontier: "
            f"NFE per env step {t['nfe']['above']} / {t['nfe']['on']} / {t['nfe']['below']}, "
            f"wall-clock per env step {t['wall']['above']} / {t['wall']['on']} / {t['wall']['below']}"
        )
        console.print(f"wrote {path}, {path.with_suffix('.png')} and {md}")


__all__ = ["frontier", "grid", "parse_bases", "verdict"]
