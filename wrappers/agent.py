"""FalconActionChunkWrapper: a chunked diffusion policy as a Gymnasium agent, with Falcon's reuse."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from .buffer import LatentBuffer
from .decision import DecisionRecord, DecisionTotals
from .falcon import FalconConfig, chunk_distance, select_start, shift_latents, tweedie
from .protocol import FalconInputError, PolicySpec
from .sampling import denoise, predict_noise_checked
from .solvers import Solver, make_solver
from .warm_start import WarmStartConfig, noised, shifted_chunk

_FALCON_SEED_SALT = 0x5DEECE66D


_AUTORESET = {"nextstep": "next_step", "samestep": "same_step", "disabled": "disabled"}


def _autoreset_mode(mode: Any) -> str | None:
    """``"next_step"``, ``"same_step"`` or ``"disabled"`` from a ``gymnasium.vector.AutoresetMode`` or a string.

    >>> from gymnasium.vector import AutoresetMode
    >>> _autoreset_mode(AutoresetMode.NEXT_STEP), _autoreset_mode("same_step"), _autoreset_mode(None)
    ('next_step', 'same_step', None)
    """
    if mode is None:
        return None
    key = str(getattr(mode, "value", mode)).replace("_", "").replace("-", "").lower()
    if key not in _AUTORESET:
        raise FalconInputError(f"autoreset_mode must be NEXT_STEP, SAME_STEP or DISABLED, got {mode!r}")
    return _AUTORESET[key]


def _generator(seed: int | None) -> torch.Generator:
    g = torch.Generator()
    if seed is None:
        g.seed()
    else:
        g.manual_seed(int(seed) % (2**63))
    return g


@dataclass
class _EnvState:
    """Everything one env's agent remembers between steps; cleared by reset."""

    noise_gen: torch.Generator
    falcon_gen: torch.Generator
    buffer: LatentBuffer | None
    queue: np.ndarray
    queue_pos: int
    t: int = 0
    decisions: int = 0
    reference: torch.Tensor | None = None
    fresh: bool = True
    warm: torch.Tensor | None = None  # warm-start baseline: the previous clean chunk or chain latent
    warm_step: int = 0
    skip_next: bool = False  # NEXT_STEP autoreset: the next observation is the old episode's last, its action ignored


class FalconActionChunkWrapper:
    """Turn a chunked diffusion policy into a Gymnasium agent that acts one env step at a time.

    It keeps the last T_o observations (padded at reset by repeating the first), the queue of T_a
    actions to execute, the previous chunk's unexecuted tail (the reference) and, with ``falcon``, the
    latent buffer. A decision runs every T_a steps. ``act`` takes one observation [D_o] or a batch
    [N, D_o] from a vector env (separate state per env, one batched network call per solver step for
    the envs that decide together). Falcon off, or ``delta=1``, samples exactly as the plain solver.
    ``action_steps`` overrides the policy's T_a (execute fewer actions per chunk: more closed-loop).
    In a vector env, ``reset(env_ids=...)`` resets the envs whose episode ended; it needs ``autoreset_mode``
    (``envs.metadata["autoreset_mode"]``): with ``NEXT_STEP`` (Gymnasium's default) the next observation of those
    envs is still the old episode's last and the vector env ignores their next action, so the agent returns zeros
    for them once and starts the new episode at the observation after; with ``SAME_STEP`` (or ``DISABLED`` and
    your own ``envs.reset(options={"reset_mask": ...})``) the next observation already starts it.

    Each env decision is recorded as a ``DecisionRecord`` (one schema on every path; see ``wrappers.decision``).
    The agent keeps the last ``stats_window`` of them (None: every one, an opt-in full log) as
    ``decision_records`` and, as dicts, ``decision_stats``; ``decision_totals`` sums every decision since the
    agent was made (or ``clear_decision_stats()``) in constant memory. ``reset`` keeps all of them.

    Example: the bundled PushT policy in a plain Gymnasium loop (``envs`` and ``checkpoints`` are the project's env
    and checkpoint packages; only the example uses them). ``PolicyObservation`` turns the env's 40-dim keypoint
    observation into the 20 dims the policy was trained on::

        >>> import gymnasium as gym
        >>> import envs
        >>> from checkpoints import bundled, load_policy
        >>> agent = FalconActionChunkWrapper(load_policy(bundled("pusht")), solver="ddim", num_inference_steps=16,
        ...                                  falcon=FalconConfig(epsilon=0.05, k_min=10), seed=0)
        >>> env = envs.PolicyObservation(gym.make("falcon/PushT-v0", obs_type="keypoints"), envs.task_spec("pusht"))
        >>> obs, info = env.reset(seed=100000)
        >>> agent.reset()
        >>> for _ in range(48):  # 6 decisions of T_a = 8 steps
        ...     obs, reward, terminated, truncated, info = env.step(agent.act(obs))
        >>> totals = agent.decision_totals
        >>> totals.decisions, totals.reused > 0, totals.nfe < 6 * 16
        (6, True, True)
    """

    def __init__(
        self,
        policy: Any,
        solver: str | Solver = "ddpm",
        num_inference_steps: int | None = None,
        falcon: FalconConfig | None = None,
        seed: int | None = None,
        device: str | torch.device = "cpu",
        solver_options: dict | None = None,
        warm_start: WarmStartConfig | None = None,
        action_steps: int | None = None,
        stats_window: int | None = 1000,
        autoreset_mode: Any = None,
    ) -> None:
        self.policy = policy
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.spec = PolicySpec.of(policy, action_steps)
        if isinstance(solver, Solver):
            self.solver = solver
        else:
            options = {"clip_sample": self.spec.clip_sample, **self.spec.scheduler_config, **(solver_options or {})}
            self.solver = make_solver(solver, policy.alphas_cumprod, num_inference_steps, **options)
        if falcon is not None and not isinstance(falcon, FalconConfig):
            raise FalconInputError(f"falcon must be a FalconConfig or None, got {type(falcon).__name__}")
        k = len(policy.alphas_cumprod)
        if falcon is not None and falcon.k_min >= k:
            raise FalconInputError(
                f"FalconConfig.k_min {falcon.k_min} >= the schedule's {k} train steps: no latent would be scored"
            )
        self.falcon = falcon
        if warm_start is not None and (falcon is not None or not isinstance(warm_start, WarmStartConfig)):
            raise FalconInputError("warm_start must be a WarmStartConfig, and is a baseline: use it without falcon")
        if warm_start is not None and warm_start.steps > self.solver.num_steps:
            raise FalconInputError(f"warm_start.steps {warm_start.steps} exceeds the solver's {self.solver.num_steps}")
        self.warm_start = warm_start
        if stats_window is not None and (
            isinstance(stats_window, bool) or not isinstance(stats_window, int | np.integer) or stats_window < 1
        ):
            raise FalconInputError(f"stats_window must be a positive int or None (keep all), got {stats_window!r}")
        self.stats_window = None if stats_window is None else int(stats_window)
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            self._expand_seeds(seed, 1)  # a bad seed is named here, not at the first act()
        self.seed = seed
        self.device = torch.device(device)
        self.num_envs: int | None = None
        self._records: deque[DecisionRecord] = deque(maxlen=self.stats_window)
        self.decision_totals = DecisionTotals()
        self._envs: list[_EnvState] = []
        self._pending_seed: int | Sequence[int] | None = seed
        self._hist = torch.empty(0)
        clip = self.solver.clip_sample_range if self.spec.clip_sample else None
        self._tweedie_clip = clip
        self._overlap = self.spec.horizon - self.spec.action_steps

    def _check_actions(self, out: Any, shape: torch.Size) -> np.ndarray:
        """The policy's ``unnormalize_action`` output as float32 numpy, refused unless it is a finite tensor of the
        input's shape [B, T_a, action_dim] (a wrong shape would broadcast or copy silently into the actions)."""
        name = f"{type(self.policy).__name__}.unnormalize_action"
        if not isinstance(out, torch.Tensor):
            raise FalconInputError(f"{name} must return a torch.Tensor, got {type(out).__name__}")
        if tuple(out.shape) != tuple(shape):
            raise FalconInputError(f"{name} returned shape {tuple(out.shape)}, expected {tuple(shape)}")
        if not torch.isfinite(out).all():
            raise FalconInputError(f"{name} returned non-finite actions (NaN or inf)")
        return out.to(torch.float32).cpu().numpy()

    # ------------------------------------------------------------------ state
    def reset(self, seed: int | Sequence[int] | None = None, env_ids: Sequence[int] | None = None) -> None:
        """Forget history, queue, reference and buffer (of all envs, or of ``env_ids``).

        ``seed``: an int (env ``i`` of the batch gets ``seed + i``) or one seed per reset env; None
        keeps each env's random streams going.
        """
        if self.num_envs is None:
            if env_ids is not None:
                raise FalconInputError("reset(env_ids=...) needs a first act() to fix the number of envs")
            self._pending_seed = seed if seed is not None else self._pending_seed
            return
        ids = list(range(self.num_envs)) if env_ids is None else [int(i) for i in env_ids]
        if any(not 0 <= i < self.num_envs for i in ids):
            raise FalconInputError(f"env_ids must lie in [0, {self.num_envs}), got {ids}")
        if env_ids is not None and self.autoreset_mode is None:
            raise FalconInputError(
                "reset(env_ids=...) inside a vector env needs to know how it autoresets: "
                "FalconActionChunkWrapper(..., autoreset_mode=envs.metadata['autoreset_mode'])"
            )
        seeds = self._expand_seeds(seed, len(ids))
        for i, s in zip(ids, seeds, strict=True):
            self._envs[i] = self._new_env(s, self._envs[i] if s is None else None)
            # NEXT_STEP: the vector env hands back the old episode's last observation once more and ignores the
            # action of that step (it resets the env then); the new episode starts at the observation after it
            self._envs[i].skip_next = env_ids is not None and self.autoreset_mode == "next_step"

    def _expand_seeds(self, seed: int | Sequence[int] | None, n: int) -> list[int | None]:
        if seed is None:
            return [None] * n
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer | Sequence | np.ndarray):
            raise FalconInputError(f"seed must be an int, a sequence of ints or None, got {seed!r}")
        if isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(n)]
        else:
            if any(isinstance(s, bool) or not isinstance(s, int | np.integer) for s in seed):
                raise FalconInputError(f"seeds must be ints, got {list(seed)!r}")
            seeds = [int(s) for s in seed]
        if len(seeds) != n:
            raise FalconInputError(f"expected {n} seeds (one per reset env), got {len(seeds)}")
        if any(not 0 <= s < 2**63 for s in seeds):  # torch's generators take 63 bits: larger seeds would repeat
            raise FalconInputError(f"seeds must lie in [0, 2**63), got {[s for s in seeds if not 0 <= s < 2**63][0]}")
        return seeds

    def _new_env(self, seed: int | None, keep: _EnvState | None = None) -> _EnvState:
        spec = self.spec
        buffer = LatentBuffer(self.falcon.buffer_size, spec.horizon, spec.latent_dim) if self.falcon else None
        if keep is not None:  # reset without a seed: streams continue
            noise_gen, falcon_gen = keep.noise_gen, keep.falcon_gen
        else:
            noise_gen = _generator(seed)
            falcon_gen = _generator(None if seed is None else seed * 2654435761 + _FALCON_SEED_SALT)
        queue = np.zeros((spec.action_steps, spec.action_dim), dtype=np.float32)
        return _EnvState(noise_gen, falcon_gen, buffer, queue, queue_pos=spec.action_steps)

    def _init_envs(self, n: int) -> None:
        self.num_envs = n
        self._envs = [self._new_env(s) for s in self._expand_seeds(self._pending_seed, n)]
        self._hist = torch.zeros((n, self.spec.obs_steps, self.spec.obs_dim))

    @property
    def buffer_bytes(self) -> int:
        """Memory held by all latent buffers (bytes)."""
        return sum(e.buffer.nbytes for e in self._envs if e.buffer is not None)

    # ------------------------------------------------------------------ statistics
    @property
    def decision_records(self) -> list[DecisionRecord]:
        """The last ``stats_window`` decision records, oldest first (the records themselves, not copies)."""
        return list(self._records)

    @property
    def decision_stats(self) -> list[dict]:
        """The last ``stats_window`` decisions as dicts (``DecisionRecord.to_dict()``), oldest first."""
        return [r.to_dict() for r in self._records]

    def clear_decision_stats(self) -> None:
        """Forget the recorded decisions and restart ``decision_totals`` (e.g. after a warm-up)."""
        self._records.clear()
        self.decision_totals = DecisionTotals()

    # ------------------------------------------------------------------ acting
    def act(self, obs: np.ndarray | Sequence[float] | torch.Tensor) -> np.ndarray:
        """Return the action for ONE env step: [D_a] for obs [D_o], or [N, D_a] for a batch [N, D_o]."""
        arr = self._check_obs(obs)
        single = arr.ndim == 1
        arr = arr[None] if single else arr
        if self.num_envs is None:
            self._init_envs(arr.shape[0])
        elif arr.shape[0] != self.num_envs:
            raise FalconInputError(
                f"expected a batch of {self.num_envs} observations (as at the first act), "
                f"got {arr.shape[0]}; call reset() on a new wrapper for another batch size"
            )
        with torch.inference_mode():
            self._push_obs(torch.from_numpy(arr))
            deciding = [
                i for i, e in enumerate(self._envs) if e.queue_pos >= self.spec.action_steps and not e.skip_next
            ]
            if deciding:
                self._decide(deciding)
            out = np.zeros((arr.shape[0], self.spec.action_dim), dtype=np.float32)
            for i, e in enumerate(self._envs):
                if e.skip_next:  # the vector env ignores this action (it resets the env in this step)
                    e.skip_next = False
                    continue
                out[i] = e.queue[e.queue_pos]
                e.queue_pos += 1
                e.t += 1
        return out[0] if single else out

    def _check_obs(self, obs: Any) -> np.ndarray:
        d = self.spec.obs_dim
        arr = obs.detach().cpu().numpy() if isinstance(obs, torch.Tensor) else np.asarray(obs)
        if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
            raise FalconInputError(f"obs must be numeric, got dtype {arr.dtype}")
        arr = arr.astype(np.float32, copy=False)
        if not (arr.ndim == 1 and arr.shape[0] == d) and not (arr.ndim == 2 and arr.shape[1] == d):
            raise FalconInputError(f"expected obs of shape ({d},) or (N, {d}) (policy obs_dim={d}), got {arr.shape}")
        if not np.isfinite(arr).all():
            bad = np.argwhere(~np.isfinite(arr))[:4].tolist()
            raise FalconInputError(f"obs contains non-finite values (NaN/inf) at indices {bad}")
        return arr

    def _push_obs(self, raw: torch.Tensor) -> None:
        norm = self.policy.normalize_obs(raw)
        if not isinstance(norm, torch.Tensor) or norm.shape != raw.shape:
            got = tuple(norm.shape) if isinstance(norm, torch.Tensor) else type(norm).__name__
            raise FalconInputError(f"normalize_obs must keep the shape {tuple(raw.shape)}, got {got}")
        norm = norm.to(torch.float32)
        self._hist = torch.cat([self._hist[:, 1:], norm[:, None]], dim=1)
        for i, e in enumerate(self._envs):
            if e.fresh and not e.skip_next:  # a skipped observation belongs to the old episode
                self._hist[i] = norm[i]
                e.fresh = False

    def _noise(self, env: _EnvState) -> torch.Tensor:
        return torch.randn((self.spec.horizon, self.spec.latent_dim), generator=env.noise_gen)

    # ------------------------------------------------------------------ one decision
    def _decide(self, rows: list[int]) -> None:
        """One decision for the envs ``rows``: select starts -> denoise -> unnormalize -> store -> record."""
        t0 = time.perf_counter()
        spec, solver = self.spec, self.solver
        n, m = len(rows), solver.num_steps
        envs = [self._envs[r] for r in rows]
        obs = self._hist[rows]
        records = [DecisionRecord(env=r, step=e.t, decision=e.decisions) for r, e in zip(rows, envs, strict=True)]

        tf = time.perf_counter()
        x, start, score_net = self._select_starts(envs, obs, records)
        chain = chain_tail = None  # every latent the chains visit, for the buffer or the chain warm start
        if self.falcon is not None or (self.warm_start is not None and self.warm_start.source == "chain"):
            chain = torch.empty((n, m, spec.horizon, spec.latent_dim))
            chain_tail = torch.empty((n, m, spec.latent_dim))
        falcon_s = time.perf_counter() - tf - score_net

        clean = denoise(
            self,
            solver,
            obs,
            x,
            start,
            lambda rr: torch.stack([self._noise(envs[int(r)]) for r in rr]),
            chain,
            chain_tail,
        )
        actions = clean[:, spec.action_start : spec.action_start + spec.action_steps, : spec.action_dim]
        actions = self._check_actions(self.policy.unnormalize_action(actions), actions.shape)
        references = clean[:, spec.action_steps :, : spec.action_dim].clone()

        tf = time.perf_counter()
        self._store(envs, start, clean, chain, chain_tail)
        falcon_s += time.perf_counter() - tf
        latency = (time.perf_counter() - t0) * 1e3
        start_t = solver.timestep_at(start).tolist()
        for j, (e, rec) in enumerate(zip(envs, records, strict=True)):
            e.reference = references[j]
            e.queue[:] = actions[j]
            e.queue_pos = 0
            e.decisions += 1
            s = int(start[j])
            rec.nfe_denoise = rec.start_index = s
            rec.nfe = s + rec.nfe_score
            rec.start_timestep = start_t[j]
            rec.batch_envs = n
            rec.latency_ms = latency
            rec.falcon_ms = falcon_s * 1e3
            rec.score_net_ms = score_net * 1e3
            self._records.append(rec)
            self.decision_totals.add(rec)

    def _select_starts(
        self, envs: list[_EnvState], obs: torch.Tensor, records: list[DecisionRecord]
    ) -> tuple[torch.Tensor, torch.Tensor, float]:
        """Where each deciding env's chain starts: Falcon's scored selection, the warm-start baseline, or fresh noise.

        Returns the start latents [n, T_p, L], their grid indices [n] (``num_steps`` = fresh Gaussian noise) and
        the seconds of the (single, batched) scoring network call; fills the records' selection fields.
        """
        n = len(envs)
        start = torch.full((n,), self.solver.num_steps, dtype=torch.long)
        x = torch.empty((n, self.spec.horizon, self.spec.latent_dim))
        picked: dict[int, tuple[torch.Tensor, int]] = {}
        score_net = 0.0
        if self.falcon is not None:
            picked, score_net = self._falcon_starts(envs, obs, records)
        elif self.warm_start is not None:
            picked = self._warm_starts(envs, records)
        for j, e in enumerate(envs):
            if j in picked:
                x[j], start[j] = picked[j]
            else:
                x[j] = self._noise(e)
        return x, start, score_net

    def _store(
        self,
        envs: list[_EnvState],
        start: torch.Tensor,
        clean: torch.Tensor,
        chain: torch.Tensor | None,
        chain_tail: torch.Tensor | None,
    ) -> None:
        """Keep what the next decisions restart from: the chains in Falcon's buffers, or the warm-start source."""
        if self.falcon is not None:
            for j, e in enumerate(envs):
                s = int(start[j])
                grid = torch.arange(1, s + 1)
                e.buffer.insert(chain[j, :s], grid, self.solver.timestep_at(grid), chain_tail[j, :s], e.t)
        if self.warm_start is not None:
            for j, e in enumerate(envs):
                e.warm = clean[j].clone() if self.warm_start.source == "chunk" else chain[j, self.warm_start.steps - 1]
                e.warm_step = e.t

    def _warm_starts(self, envs: list[_EnvState], records: list[DecisionRecord]) -> dict[int, tuple[torch.Tensor, int]]:
        """Warm-start baseline: every env with a previous decision starts at the fixed grid index."""
        ws = self.warm_start
        ab = float(self.solver.alphas_cumprod[self.solver.timestep_at(torch.tensor(ws.steps))])
        out = {}
        for j, e in enumerate(envs):
            if e.warm is None:
                continue
            if ws.source == "chunk":
                out[j] = (noised(shifted_chunk(e.warm, e.t - e.warm_step), ab, self._noise(e)), ws.steps)
            else:
                out[j] = (e.warm, ws.steps)
            records[j].source_step = e.warm_step
        return out

    def _falcon_starts(
        self, envs: list[_EnvState], obs: torch.Tensor, records: list[DecisionRecord]
    ) -> tuple[dict[int, tuple[torch.Tensor, int]], float]:
        """Falcon: explore (probability ``delta``, or no reference yet) or score the buffer; {row: start}, seconds."""
        cfg = self.falcon
        scored: list[int] = []
        for j, e in enumerate(envs):
            explore = cfg.delta > 0 and float(torch.rand((), generator=e.falcon_gen)) < cfg.delta
            records[j].explored = explore or e.reference is None
            if not records[j].explored:
                scored.append(j)
        return self._score_and_select(scored, envs, obs, records) if scored else ({}, 0.0)

    def _score_and_select(
        self, scored: list[int], envs: list[_EnvState], obs: torch.Tensor, records: list[DecisionRecord]
    ) -> tuple[dict[int, tuple[torch.Tensor, int]], float]:
        """Score every eligible buffered latent of the ``scored`` envs in ONE network call; pick starts.

        Returns {row: (start latent, grid index)} and the seconds the scoring network call took.
        """
        cfg, spec = self.falcon, self.spec
        parts, owners = [], []
        for j in scored:
            e = envs[j]
            b = e.buffer
            keep = torch.nonzero(b.timestep >= cfg.k_min).flatten()
            if cfg.recent_only and len(keep):  # only the previous decision's chain
                keep = keep[b.step[keep] == b.step[keep].max()]
            if cfg.score_stride > 1 and len(keep) > 1:  # every s-th noise level, lowest first
                keep = keep[torch.argsort(b.timestep[keep], stable=True)][:: cfg.score_stride]
            if 0 < cfg.max_scored < len(keep):  # the m least noisy at or above k_min
                keep = keep[torch.argsort(b.timestep[keep], stable=True)][: cfg.max_scored]
            if len(keep) == 0:
                records[j].empty_candidates = True
                continue
            lat, ts, gi = b.latents[keep], b.timestep[keep], b.grid_index[keep]
            ab = self.solver.alphas_cumprod[ts]
            if cfg.shift:
                lat = shift_latents(lat, b.tail[keep], ab, e.t - b.step[keep], e.falcon_gen)
            parts.append((j, lat, ts, gi, ab, b.step[keep]))
            owners.append(torch.full((len(keep),), j, dtype=torch.long))
        if not parts:
            return {}, 0.0
        lat = torch.cat([p[1] for p in parts]) if len(parts) > 1 else parts[0][1]
        ts = torch.cat([p[2] for p in parts]) if len(parts) > 1 else parts[0][2]
        ab = torch.cat([p[4] for p in parts]) if len(parts) > 1 else parts[0][4]
        owner = torch.cat(owners) if len(owners) > 1 else owners[0]
        tn = time.perf_counter()
        eps = predict_noise_checked(self, obs[owner], lat, ts)
        net_s = time.perf_counter() - tn
        est = tweedie(lat, eps, ab, self._tweedie_clip)[:, : self._overlap, : spec.action_dim]
        picked: dict[int, tuple[torch.Tensor, int]] = {}
        offset = 0
        for j, plat, pts, pgi, _, pstep in parts:
            k = len(pts)
            d = chunk_distance(est[offset : offset + k], envs[j].reference, cfg.dist)
            offset += k
            choice, ncand = select_start(d, pts, cfg.epsilon, cfg.kappa, envs[j].falcon_gen)
            rec = records[j]
            rec.nfe_score = 1
            rec.score_batch = k
            rec.score_call_batch = len(ts)
            rec.candidates = ncand
            rec.min_distance = float(d.min())
            rec.empty_candidates = choice is None
            if choice is not None:
                picked[j] = (plat[choice], int(pgi[choice]))
                rec.source_step = int(pstep[choice])
        return picked, net_s

    # the wrapper passes itself to `denoise` so the network runs on `device`
    def predict_noise(self, obs: torch.Tensor, latents: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor:
        """Run the policy's noise predictor on ``device`` (bookkeeping stays on the CPU)."""
        if self.device.type == "cpu":
            return self.policy.predict_noise(obs, latents, timesteps)
        d = self.device
        return self.policy.predict_noise(obs.to(d), latents.to(d), timesteps.to(d)).cpu()
