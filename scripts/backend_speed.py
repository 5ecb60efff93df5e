"""Episodes per minute, process pool vs Ray, for the same episodes (issue: Ray within 10% of the pool).

Runs `falcon eval` three times per case on both cores (2 workers x 1 thread): `--backend local`; `--backend ray`,
which starts a local Ray instance for the command (its wall-clock includes that and the actors' start); and
`--backend ray --address auto` against an instance started beforehand (`ray start --head --num-cpus 2`), as on a
cluster. Writes benchmarks/backend_speed.json: each command's wall-clock, episodes per minute, and whether the runs
hold the same episodes (timings aside).
Usage: .venv/bin/python scripts/backend_speed.py [--smoke]   (run it with nothing else on the machine)
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

CASES = [("lift", ["--solver", "ddim"]), ("pusht", ["--solver", "ddpm"])]
TIMING = {"wall_s", "max_rss_mb", "latency_ms", "falcon_ms", "score_net_ms"}


def strip(obj):
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if k not in TIMING}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def main() -> None:
    smoke = "--smoke" in sys.argv
    episodes = 2 if smoke else 20
    out = Path("results/backend")
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for env, opts in CASES:
        runs = {}
        for backend in ("local", "ray", "ray-running"):
            path = out / f"{env}_{backend}.json"
            cmd = [".venv/bin/falcon", "eval", env, *opts, "--episodes", str(episodes), "--json", str(path)]
            cmd += ["--workers", "2", "--threads", "1", "--backend", backend.split("-")[0]]
            if backend == "ray-running":
                cmd += ["--address", "auto"]
                subprocess.run(
                    [".venv/bin/ray", "start", "--head", "--num-cpus", "2", "--include-dashboard", "false"],
                    check=True,
                    capture_output=True,
                )
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            wall = time.perf_counter() - t0
            if backend == "ray-running":
                subprocess.run([".venv/bin/ray", "stop"], check=True, capture_output=True)
            record = json.loads(path.read_text())
            runs[backend] = (wall, record)
            episode_s = sum(e["wall_s"] for r in record["runs"] for e in r["episodes"])
            rows.append({
                "env": env, "backend": backend, "command": " ".join(cmd[1:]), "episodes": episodes,
                "wall_s": wall, "episodes_per_minute": 60 * episodes / wall, "episode_seconds": episode_s,
            })  # fmt: skip
            print(f"{env} {backend}: {wall:.1f} s, {60 * episodes / wall:.2f} episodes/min")
        episodes_of = {b: strip([r["episodes"] for r in rec["runs"]]) for b, (_, rec) in runs.items()}
        local = runs["local"][0]
        for backend in ("ray", "ray-running"):
            wall = runs[backend][0]
            same = episodes_of[backend] == episodes_of["local"]
            rows.append({
                "env": env, "backend": backend, "same_episodes": same, "over_local": wall / local,
                "overhead_s_per_episode": (wall - local) / episodes,
            })  # fmt: skip
            print(f"{env} {backend}: same episodes {same}, wall-clock / pool {wall / local:.3f}")
    if not smoke:
        from falcon_cli.bench.report import machine_description

        summary = {"machine": machine_description(), "date": time.strftime("%Y-%m-%d"), "rows": rows}
        Path("benchmarks/backend_speed.json").write_text(json.dumps(summary, indent=1) + "\n")
        print("wrote benchmarks/backend_speed.json")


if __name__ == "__main__":
    main()
