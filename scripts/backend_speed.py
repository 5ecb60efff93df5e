"""Episodes per minute, process pool vs Ray, for the same episodes (issue: Ray within 10% of the pool).

Runs `falcon eval` three ways per case on both cores (2 workers x 1 thread): `--backend local`; `--backend ray`,
which starts a local Ray instance for the command (its wall-clock includes that and the actors' start); and
`--backend ray --address auto` against an instance started beforehand (`ray start --head --num-cpus 2`), as on a
cluster. Each way runs the 20 episodes and, beside them, the first 2 alone: a backend's cost per command (start,
policy, shut-down) is the 2-episode run's wall-clock over the pool's, its cost per episode the difference of the
slopes, (20-episode wall - 2-episode wall) / 18, against the pool's. Runs vary by 10-20% on this machine, so each case
is repeated (`--repeats`, default 3) with the three ways in a rotating order (drift shared out), and the summary gives
per way the medians of the wall-clock, of the ratio to the pool run of the same repeat (median, lowest, highest) and
of the two costs. Writes benchmarks/backend_speed.json: each command's wall-clock, episodes per minute, whether the
runs hold the same episodes (timings aside), and that summary; `--env lift` (or pusht) runs that case alone, into
benchmarks/backend_speed_lift.json (more repeats of the short case in the same time).
Usage: .venv/bin/python scripts/backend_speed.py [--smoke] [--repeats N] [--env E]   (with nothing else running)
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

CASES = [("lift", ["--solver", "ddim"]), ("pusht", ["--solver", "ddpm"])]
BACKENDS = ("local", "ray", "ray-running")
TIMING = {"wall_s", "max_rss_mb", "latency_ms", "falcon_ms", "score_net_ms"}


def strip(obj):
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if k not in TIMING}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def run_once(env: str, opts: list[str], backend: str, episodes: int, out: Path) -> tuple[float, dict, str]:
    """One `falcon eval` command: its wall-clock, its JSON record and its command line."""
    path = out / f"{env}_{backend}.json"
    cmd = [".venv/bin/falcon", "eval", env, *opts, "--episodes", str(episodes), "--json", str(path)]
    cmd += ["--workers", "2", "--threads", "1", "--backend", backend.split("-")[0]]
    if backend == "ray-running":
        cmd += ["--address", "auto"]
        # Ray >= 2.61 authenticates every cluster with a token: made once in ~/.ray/auth_token, then reused (a Ray
        # before 2.52 has no such command and needs no token: its failure is not checked)
        subprocess.run([".venv/bin/ray", "get-auth-token", "--generate"], check=False, capture_output=True)
        subprocess.run(
            [".venv/bin/ray", "start", "--head", "--num-cpus", "2", "--include-dashboard", "false"],
            check=True,
            capture_output=True,
        )
    t0 = time.perf_counter()
    try:
        subprocess.run(cmd, check=True, capture_output=True)
    finally:
        wall = time.perf_counter() - t0
        if backend == "ray-running":
            subprocess.run([".venv/bin/ray", "stop"], check=True, capture_output=True)
    return wall, json.loads(path.read_text()), " ".join(cmd[1:])


def main() -> None:
    smoke = "--smoke" in sys.argv
    repeats = int(sys.argv[sys.argv.index("--repeats") + 1]) if "--repeats" in sys.argv else (1 if smoke else 3)
    episodes = 2 if smoke else 20
    short = 1 if smoke else 2  # the short run beside each long one: a backend's cost per command
    out = Path("results/backend")
    out.mkdir(parents=True, exist_ok=True)
    rows, summary_rows = [], []
    only = sys.argv[sys.argv.index("--env") + 1] if "--env" in sys.argv else None
    cases = [c for c in CASES if only in (None, c[0])]
    if not cases:
        print(f"--env must be one of {', '.join(c[0] for c in CASES)}, got {only!r}", file=sys.stderr)
        sys.exit(2)
    for env, opts in cases:
        walls: dict[str, list[float]] = {b: [] for b in BACKENDS}
        ratios: dict[str, list[float]] = {b: [] for b in BACKENDS[1:]}
        per_command: dict[str, list[float]] = {b: [] for b in BACKENDS[1:]}
        per_episode: dict[str, list[float]] = {b: [] for b in BACKENDS[1:]}
        for rep in range(repeats):
            order = BACKENDS[rep % 3 :] + BACKENDS[: rep % 3]  # rotate: each way runs first, second and third
            runs, shorts = {}, {}
            for backend in order:
                shorts[backend] = run_once(env, opts, backend, short, out)[0]
                wall, record, command = run_once(env, opts, backend, episodes, out)
                runs[backend] = (wall, record)
                walls[backend].append(wall)
                episode_s = sum(e["wall_s"] for r in record["runs"] for e in r["episodes"])
                rows.append({
                    "env": env, "backend": backend, "repeat": rep, "command": command, "episodes": episodes,
                    "wall_s": wall, "episodes_per_minute": 60 * episodes / wall, "episode_seconds": episode_s,
                })  # fmt: skip
                print(f"{env} {backend} (repeat {rep}): {wall:.1f} s, {60 * episodes / wall:.2f} episodes/min; "
                      f"{short} episode(s): {shorts[backend]:.1f} s")  # fmt: skip
            episodes_of = {b: strip([r["episodes"] for r in rec["runs"]]) for b, (_, rec) in runs.items()}
            local = runs["local"][0]
            for backend in BACKENDS[1:]:
                wall = runs[backend][0]
                same = episodes_of[backend] == episodes_of["local"]
                ratios[backend].append(wall / local)
                command_s = shorts[backend] - shorts["local"]
                episode_s = ((wall - shorts[backend]) - (local - shorts["local"])) / (episodes - short)
                per_command[backend].append(command_s)
                per_episode[backend].append(episode_s)
                rows.append({
                    "env": env, "backend": backend, "repeat": rep, "same_episodes": same, "over_local": wall / local,
                    "overhead_s_per_episode": (wall - local) / episodes, "short_episodes": short,
                    "short_wall_s": shorts[backend], "local_short_wall_s": shorts["local"],
                    "overhead_s_per_command": command_s, "overhead_s_per_added_episode": episode_s,
                })  # fmt: skip
                print(f"{env} {backend} (repeat {rep}): same episodes {same}, wall-clock / pool {wall / local:.3f}")
        for backend in BACKENDS:
            med = statistics.median(walls[backend])
            entry = {"env": env, "backend": backend, "repeats": repeats, "median_wall_s": med}
            entry["median_episodes_per_minute"] = 60 * episodes / med
            if backend != "local":
                r = ratios[backend]
                entry |= {"median_over_local": statistics.median(r), "min_over_local": min(r), "max_over_local": max(r)}
                entry["median_overhead_s_per_episode"] = (med - statistics.median(walls["local"])) / episodes
                entry["median_overhead_s_per_command"] = statistics.median(per_command[backend])
                entry["median_overhead_s_per_added_episode"] = statistics.median(per_episode[backend])
            summary_rows.append(entry)
            print(json.dumps(entry))
    if not smoke:
        from falcon_cli.bench.report import machine_description

        summary = {
            "machine": machine_description(),
            "date": time.strftime("%Y-%m-%d"),
            "command": " ".join([".venv/bin/python", "scripts/backend_speed.py", *sys.argv[1:]]),
            "summary": summary_rows,
            "rows": rows,
        }
        dest = Path("benchmarks/backend_speed.json" if only is None else f"benchmarks/backend_speed_{only}.json")
        dest.write_text(json.dumps(summary, indent=1) + "\n")
        print(f"wrote {dest}")


if __name__ == "__main__":
    main()
