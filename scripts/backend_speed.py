"""Episodes per minute, process pool vs Ray, for the same episodes (issue: Ray within 10% of the pool).

Runs `falcon eval` twice per case, `--backend local` then `--backend ray`, on both cores (2 workers x 1 thread),
and writes benchmarks/backend_speed.json: each command's wall-clock (Ray's includes starting its local instance
and actors), episodes per minute, and whether the two JSONs hold the same episodes (timings aside).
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
        for backend in ("local", "ray"):
            path = out / f"{env}_{backend}.json"
            cmd = [".venv/bin/falcon", "eval", env, *opts, "--episodes", str(episodes), "--json", str(path)]
            cmd += ["--workers", "2", "--threads", "1", "--backend", backend]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            wall = time.perf_counter() - t0
            record = json.loads(path.read_text())
            runs[backend] = (wall, record)
            episode_s = sum(e["wall_s"] for r in record["runs"] for e in r["episodes"])
            rows.append({
                "env": env, "backend": backend, "command": " ".join(cmd[1:]), "episodes": episodes,
                "wall_s": wall, "episodes_per_minute": 60 * episodes / wall, "episode_seconds": episode_s,
            })  # fmt: skip
            print(f"{env} {backend}: {wall:.1f} s, {60 * episodes / wall:.2f} episodes/min")
        same = strip(runs["local"][1]["runs"]) == strip(runs["ray"][1]["runs"])
        (local, _), (on_ray, _) = runs["local"], runs["ray"]
        rows.append({"env": env, "same_episodes": same, "ray_over_local": on_ray / local,
                     "ray_overhead_s_per_episode": (on_ray - local) / episodes})  # fmt: skip
        print(f"{env}: same episodes {same}, Ray / pool wall-clock {on_ray / local:.3f}")
    if not smoke:
        from falcon_cli.bench.report import machine_description

        summary = {"machine": machine_description(), "date": time.strftime("%Y-%m-%d"), "rows": rows}
        Path("benchmarks/backend_speed.json").write_text(json.dumps(summary, indent=1) + "\n")
        print("wrote benchmarks/backend_speed.json")


if __name__ == "__main__":
    main()
