"""A scripted PushT expert that plans pushes by simulating them on a copy of the world (privileged state).

Each plan scores ~70 contact points fixed on the T's outline, each pushed along its inward normal by a few
lengths, by simulating the push exactly; the cost is the RMS distance of 10 T points to their goal places,
plus a travel/push time penalty that shrinks near the goal (so small final corrections still pay). The agent
then travels to the chosen start on a path around the T (a visibility graph), re-checks the push length from
its true state, pushes, holds, and re-plans (docs/envs.md 1.10).
"""

from __future__ import annotations

import heapq

import numpy as np
from shapely.geometry import LineString, Point, Polygon

from .pusht import AGENT_RADIUS, GOAL_POSE, PushTSim, t_polygons

# T points whose goal distance is the cost: the 8 outline corners, the bar and stem centres
COST_POINTS = np.array(
    [(-60, 0), (60, 0), (60, 30), (15, 30), (15, 120), (-15, 120), (-15, 30), (-60, 30), (0, 15), (0, 75)],
    dtype=np.float64,
)
OUTLINE = [(-60, 0), (60, 0), (60, 30), (15, 30), (15, 120), (-15, 120), (-15, 30), (-60, 30)]  # counter-clockwise
TRAVEL_STEP, PUSH_STEP, HOLD_STEPS = 15.0, 12.0, 4
STANDOFF = 5.0
LENGTHS = np.array([1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0])


def _rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def pose_cost(pose: np.ndarray) -> float:
    """RMS distance (px) of the cost points at ``pose`` to their places at the goal pose."""
    now = COST_POINTS @ _rot(pose[2]).T + pose[:2]
    goal = COST_POINTS @ _rot(GOAL_POSE[2]).T + GOAL_POSE[:2]
    return float(np.sqrt(((now - goal) ** 2).sum(1).mean()))


def _contacts() -> tuple[np.ndarray, np.ndarray]:
    """Contact points on the outline (block frame) every ~8 px, with inward push directions."""
    pts, dirs = [], []
    poly = Polygon(OUTLINE)
    n = len(OUTLINE)
    for i in range(n):
        a, b = np.array(OUTLINE[i], float), np.array(OUTLINE[(i + 1) % n], float)
        edge = b - a
        length = np.linalg.norm(edge)
        inward = np.array([-edge[1], edge[0]]) / length  # left normal of a counter-clockwise outline
        if not poly.contains(Point(*(a + edge / 2 + inward))):
            inward = -inward
        k = max(1, int(round(length / 8)))
        for j in range(k):
            pts.append(a + edge * (j + 0.5) / k)
            dirs.append(inward)
        # convex corners: push diagonally too
        prev = np.array(OUTLINE[i - 1], float)
        e_prev = a - prev
        cross = e_prev[0] * edge[1] - e_prev[1] * edge[0]
        if cross > 0:  # a left turn on a counter-clockwise outline is a convex corner
            n_prev = np.array([-e_prev[1], e_prev[0]]) / np.linalg.norm(e_prev)
            if not poly.contains(Point(*(a - e_prev / 2 + n_prev))):
                n_prev = -n_prev
            diag = inward + n_prev
            pts.append(a.copy())
            dirs.append(diag / np.linalg.norm(diag))
    return np.array(pts), np.array(dirs)


CONTACTS, CONTACT_DIRS = _contacts()


class PushTExpert:
    """Scripted PushT expert. ``act(agent_xy, agent_velocity, block_pose)`` returns the next target position.

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/PushT-v0"); obs, info = env.reset(seed=100000)
        >>> expert = PushTExpert(seed=0)
        >>> sim = env.unwrapped.sim
        >>> action = expert.act(sim.agent_xy, sim.agent_velocity, sim.block_pose)
    """

    def __init__(self, seed: int | None = None, time_penalty: float = 0.25, tie_noise: float = 0.02) -> None:
        self.rng = np.random.default_rng(seed)
        self.sim = PushTSim()
        self.time_penalty = time_penalty
        self.tie_noise = tie_noise
        self.reset()

    def reset(self) -> None:
        """Forget the current plan (a new episode)."""
        self._plan: list[np.ndarray] = []
        self._pending: tuple[int, np.ndarray] | None = None  # contact to push on arrival
        self.plans = 0

    # ------------------------------------------------------------------ simulation
    def _simulate_push(self, agent_xy, agent_vel, block_pose, start, direction, length) -> tuple[np.ndarray, int]:
        """Block pose after travelling the last bit to ``start`` and pushing ``length`` px; and the push steps."""
        self.sim = PushTSim()  # a fresh world: pymunk's contact cache would otherwise leak between simulations
        self.sim.set_pose(agent_xy, agent_vel, block_pose)
        actions = self._push_actions(start, direction, length)
        for a in actions:
            self.sim.step(a)
        return self.sim.block_pose, len(actions)

    @staticmethod
    def _push_actions(start: np.ndarray, direction: np.ndarray, length: float) -> list[np.ndarray]:
        total = STANDOFF + length
        n = max(1, int(np.ceil(total / PUSH_STEP)))
        sweep = [start + direction * total * (i + 1) / n for i in range(n)]
        return sweep + [sweep[-1]] * HOLD_STEPS

    @staticmethod
    def _retract_actions(end: np.ndarray, direction: np.ndarray) -> list[np.ndarray]:
        """Back off along the push direction so the next travel starts clear of the block."""
        return [end - direction * 12.0, end - direction * 24.0]

    def _world_contacts(self, block_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rot = _rot(block_pose[2])
        pts = CONTACTS @ rot.T + block_pose[:2]
        dirs = CONTACT_DIRS @ rot.T
        starts = pts - dirs * (STANDOFF + AGENT_RADIUS)
        return starts, dirs

    # ------------------------------------------------------------------ planning
    def _obstacle(self, block_pose: np.ndarray, margin: float) -> Polygon:
        parts = [Polygon(p) for p in t_polygons(block_pose)]
        return parts[0].union(parts[1]).buffer(margin, join_style=2)

    def _path(self, a: np.ndarray, b: np.ndarray, block_pose: np.ndarray) -> list[np.ndarray]:
        """Shortest path from a to b around the T (visibility graph over waypoints ~30 px off the outline)."""
        obstacle = self._obstacle(block_pose, AGENT_RADIUS + 2)
        if not LineString([a, b]).intersects(obstacle):
            return [b]
        prefix = []
        if obstacle.contains(Point(*a)):  # still touching the block: step out to the nearest clear point first
            ring = obstacle.exterior
            q = np.array(ring.interpolate(ring.project(Point(*a))).coords[0])
            out = q - a
            a = q + 4 * out / max(np.linalg.norm(out), 1e-6)
            prefix = [a]
            if not LineString([a, b]).intersects(obstacle):
                return prefix + [b]
        way = self._obstacle(block_pose, AGENT_RADIUS + 15)
        nodes = [a, b] + [np.array(p) for p in list(way.exterior.coords)[:-1]]
        nodes = [p for i, p in enumerate(nodes) if i < 2 or (6 < p[0] < 506 and 6 < p[1] < 506)]
        n = len(nodes)
        dist = [np.inf] * n
        prev = [-1] * n
        dist[0] = 0.0
        heap = [(0.0, 0)]
        while heap:
            d, i = heapq.heappop(heap)
            if d > dist[i]:
                continue
            if i == 1:
                break
            for j in range(n):
                if j == i:
                    continue
                seg = LineString([nodes[i], nodes[j]])
                if seg.intersects(obstacle) and not (j == 1 and seg.length < 1e-6):
                    continue
                nd = d + float(np.linalg.norm(nodes[i] - nodes[j]))
                if nd < dist[j]:
                    dist[j], prev[j] = nd, i
                    heapq.heappush(heap, (nd, j))
        if not np.isfinite(dist[1]):
            return prefix + [b]
        path, i = [], 1
        while i != 0:
            path.append(nodes[i])
            i = prev[i]
        return prefix + path[::-1]

    @staticmethod
    def _travel_actions(a: np.ndarray, path: list[np.ndarray]) -> list[np.ndarray]:
        out, cur = [], a
        for p in path:
            seg = p - cur
            n = max(1, int(np.ceil(np.linalg.norm(seg) / TRAVEL_STEP)))
            out += [cur + seg * (i + 1) / n for i in range(n)]
            cur = p
        return out

    def _penalty(self, cost: float) -> float:
        return self.time_penalty * min(1.0, cost / 40.0)

    def _choose(self, agent_xy, block_pose) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """Pick (start, direction, travel path) by simulating every candidate push."""
        cost_now = pose_cost(block_pose)
        starts, dirs = self._world_contacts(block_pose)
        occupied = self._obstacle(block_pose, AGENT_RADIUS + 1)
        lengths = LENGTHS[LENGTHS <= min(128.0, 2.5 * cost_now + 2)]
        lam = self._penalty(cost_now)
        best, best_score = None, np.inf
        for k in range(len(starts)):
            s = starts[k]
            if not (10 < s[0] < 502 and 10 < s[1] < 502) or occupied.contains(Point(*s)):
                continue
            travel = float(np.linalg.norm(s - agent_xy)) / TRAVEL_STEP
            for length in lengths:
                pose, steps = self._simulate_push(s, np.zeros(2), block_pose, s, dirs[k], length)
                score = pose_cost(pose) + lam * (travel + steps)
                score *= 1 + self.tie_noise * self.rng.standard_normal()
                if score < best_score:
                    best, best_score = k, score
        if best is None:
            return agent_xy, np.zeros(2), [agent_xy]
        return starts[best], dirs[best], self._path(agent_xy, starts[best], block_pose)

    def _best_length(self, agent_xy, agent_vel, block_pose, start, direction) -> float:
        cost_now = pose_cost(block_pose)
        lam = self._penalty(cost_now)
        scores = []
        for length in LENGTHS[LENGTHS <= min(128.0, 2.5 * cost_now + 2)]:
            pose, steps = self._simulate_push(agent_xy, agent_vel, block_pose, start, direction, length)
            scores.append((pose_cost(pose) + lam * steps, length))
        return min(scores)[1] if scores else 1.0

    def act(self, agent_xy: np.ndarray, agent_velocity: np.ndarray, block_pose: np.ndarray) -> np.ndarray:
        """Next action (a target position) from the true state."""
        agent_xy, agent_velocity, block_pose = (
            np.asarray(v, dtype=np.float64) for v in (agent_xy, agent_velocity, block_pose)
        )
        if not self._plan:
            if self._pending is not None:  # arrived: re-check the push length from the true state, then push
                start, direction = self._pending
                self._pending = None
                length = self._best_length(agent_xy, agent_velocity, block_pose, start, direction)
                push = self._push_actions(start, direction, length)
                self._plan = push + self._retract_actions(push[-1], direction)
            else:
                self.plans += 1
                start, direction, path = self._choose(agent_xy, block_pose)
                self._plan = self._travel_actions(agent_xy, path) + [start, start]
                self._pending = (start, direction)
        return self._plan.pop(0)


def expert_episode(
    seed: int, max_steps: int = 300, reset_to_state: list[float] | None = None, legacy: bool = True
) -> dict:
    """Run the expert for one episode from reset seed ``seed`` (or ``reset_to_state``); return its records.

    Records (one row per env step, the observation before the action): ``state`` [T, 5], ``keypoint``
    [T, 9, 2], ``action`` [T, 2]; outcome: ``success``, ``max_reward``, ``final_reward``, ``steps``.
    """
    from .pusht import PushTEnv

    env = PushTEnv(obs_type="state", legacy=legacy)
    options = {"reset_to_state": reset_to_state} if reset_to_state is not None else None
    obs, info = env.reset(seed=seed, options=options)
    expert = PushTExpert(seed=seed)
    states, keypoints, actions = [], [], []
    rewards = [0.0]
    for _ in range(max_steps):
        sim = env.sim
        states.append(obs)
        keypoints.append(env.keypoints())
        action = expert.act(sim.agent_xy, sim.agent_velocity, sim.block_pose)
        actions.append(action)
        obs, reward, terminated, _, info = env.step(action)
        rewards.append(reward)
        if terminated:
            break
    return {
        "seed": seed,
        "state": np.asarray(states, dtype=np.float32),
        "keypoint": np.asarray(keypoints, dtype=np.float32),
        "action": np.asarray(actions, dtype=np.float32),
        "success": bool(info["is_success"]),
        "max_reward": float(max(rewards)),
        "final_reward": float(rewards[-1]),
        "steps": len(actions),
    }
