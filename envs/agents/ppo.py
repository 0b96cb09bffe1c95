"""``ppo``: a search policy learned with PPO (stable-baselines3, optional extra ``[rl]``).

Why this split: what a learned explorer must discover is *where to move* within the time
budget; reading a label once it is under the finger is the identification step every agent
shares (template matching against the label set, :mod:`envs.agents.base`). So the policy
outputs the finger velocity; whenever the felt map shows a new label-level pin, the shared
inspection and identification step takes over (and answers "found" on the target); when the
budget is about to run out the agent answers "not_present". The random walk and the scripted
patterns run the very same step, so locate success compares search strategies, nothing else.

Policy input (a flat float32 vector, MlpPolicy): touch / 255 (k*k), position (2), velocity (2),
time (1), the locate target one-hot (n labels), and the agent's own memory of where it has
been: the fraction of active pins felt in each cell of a ``GRID`` coarse grid over the device.

Action: a direction (Box(2), normalised; the finger moves at the scripted agents' search speed,
80 mm/s) held for ``ACTION_REPEAT`` env steps (0.2 s): a heading, not a jitter at 25 Hz, which
also shortens the horizon the policy must plan over five-fold.

Training (:mod:`envs.train_ppo`) runs :class:`PPOSearchEnv`: one policy step = ``ACTION_REPEAT``
env steps, or, when a candidate is met, the whole inspection (its reward summed). Its reward is the
locate reward plus a training-only coverage bonus (``coverage_bonus`` x the fraction of active
pins newly felt) that tells the policy early on that new ground is worth visiting; evaluation
uses the plain locate success.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from semsynth.errors import InputError

from .base import ScriptedAgent

GRID = (6, 8)  # chosen here: cells of about 10 x 10 pins on basisr, ~3 finger widths
ACTION_REPEAT = 5  # chosen here: env steps per policy decision (0.2 s at 25 Hz)
NEED_POLICY = object()  # yielded by the behaviour when the policy must choose the velocity
DEFAULT_POLICY = Path(__file__).resolve().parent.parent / "policies" / "ppo_locate_zatout2021.zip"


class LearnedSearchAgent(ScriptedAgent):
    """The shared behaviour with the search pattern replaced by a policy's velocity."""

    name = "ppo"

    def __init__(self, env, seed: int | None = None):
        super().__init__(env, seed)
        gr, gc = GRID
        self._cell_r = np.minimum((np.arange(self.rows) * gr) // self.rows, gr - 1)
        self._cell_c = np.minimum((np.arange(self.cols) * gc) // self.cols, gc - 1)
        cell = self._cell_r[:, None] * gc + self._cell_c[None, :]
        self._cell = cell
        self._n_active_cell = np.bincount(cell[self.active], minlength=gr * gc).astype(np.float64)
        self._n_active = float(self.active.sum())
        n = len(self.env.label_names)
        self.obs_dim = self.k * self.k + 5 + n + gr * gc

    def reset(self, obs, info):
        super().reset(obs, info)
        self._held = 0  # env steps left on the current policy heading
        self._heading = (0.0, 0.0)

    def heading(self, a) -> tuple[float, float]:
        """Policy action -> finger velocity command: the direction of ``a`` at search speed."""
        ax, ay = float(np.clip(a[0], -1, 1)), float(np.clip(a[1], -1, 1))
        n = (ax * ax + ay * ay) ** 0.5
        if n < 1e-6:
            return 0.0, 0.0
        return ax / n * self.search_speed, ay / n * self.search_speed

    def hold(self, a) -> None:
        self._heading = self.heading(a)
        self._held = ACTION_REPEAT

    def _main(self):
        while True:
            cand = self._new_candidate()
            if cand is not None:
                yield from self._handle(cand)
                continue
            yield NEED_POLICY

    def coverage(self) -> float:
        return float(((self.map.w > 0) & self.active).sum()) / self._n_active

    def policy_obs(self) -> np.ndarray:
        o = self.obs
        felt = (self.map.w > 0) & self.active
        per_cell = np.bincount(self._cell[felt], minlength=len(self._n_active_cell))
        with np.errstate(invalid="ignore", divide="ignore"):
            visited = np.where(self._n_active_cell > 0, per_cell / np.maximum(self._n_active_cell, 1), 1.0)
        tgt = o.get("target")
        if tgt is None:
            tgt = np.zeros(len(self.env.label_names), np.float32)
        return np.concatenate([np.asarray(o["touch"], np.float32) / 255.0, o["position"], o["velocity"], o["time"],
                               tgt, visited]).astype(np.float32)


class PPOAgent(LearnedSearchAgent):
    """Evaluation / CLI: the trained policy (a stable-baselines3 zip) drives the search."""

    def __init__(self, env, policy: str | Path | None = None, seed: int | None = None):
        super().__init__(env, seed)
        try:
            from stable_baselines3 import PPO
        except ImportError as exc:
            raise InputError("the ppo agent needs stable-baselines3: pip install 'semsynth[rl]'") from exc
        path = Path(policy) if policy else DEFAULT_POLICY
        if not path.exists():
            raise InputError("no trained PPO policy here (train one: python -m envs.train_ppo --out FILE)", path)
        self.model = PPO.load(str(path), device="cpu")
        want = self.model.observation_space.shape
        if want != (self.obs_dim,):
            raise InputError(f"policy expects observations of shape {want}, this env gives ({self.obs_dim},): "
                             "it was trained for another label set or device", path)

    def next_command(self, obs, info):
        cmd = super().next_command(obs, info)
        if cmd is NEED_POLICY:
            if self._held <= 0:
                a, _ = self.model.predict(self.policy_obs(), deterministic=True)
                self.hold(a)
            self._held -= 1
            return self._heading
        return cmd


class PPOSearchEnv(gym.Env):
    """Training env: the policy's action is the finger velocity, the shared behaviour does the rest."""

    metadata = {"render_modes": []}

    def __init__(self, env_id: str = "SemSynth/TactileLocate-v0", coverage_bonus: float = 1.0, **kwargs):
        super().__init__()
        self.inner = gym.make(env_id, **kwargs)
        self.agent = LearnedSearchAgent(self.inner)
        self.coverage_bonus = float(coverage_bonus)
        self.observation_space = spaces.Box(-1.0, 1.0, (self.agent.obs_dim,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        obs, info = self.inner.reset(seed=seed)
        self.agent.rng = np.random.default_rng(seed)
        self.agent.reset(obs, info)
        self._obs, self._info = obs, info
        self._cov = self.agent.coverage()
        cmd = self.agent.next_command(obs, info)
        self._pending = cmd  # normally NEED_POLICY; else a command to play before asking
        return self.agent.policy_obs(), {}

    def step(self, action):
        a = np.clip(np.asarray(action, np.float64), -1, 1)
        if not np.isfinite(a).all():
            raise ValueError("action contains NaN or inf")
        total = 0.0
        cmd = self._pending
        agent = self.agent
        agent.hold(a)
        while True:
            if cmd is NEED_POLICY:
                if agent._held <= 0:
                    break
                agent._held -= 1
                cmd = agent._heading
            obs, r, te, tr, info = self.inner.step(self.agent.encode(cmd))
            total += r
            if te or tr:
                self._pending = None
                cov = self.agent.coverage()
                total += self.coverage_bonus * (cov - self._cov)
                return self._final_obs(obs), float(total), bool(te), bool(tr), dict(info)
            cmd = self.agent.next_command(obs, info)
        self._pending = cmd
        cov = self.agent.coverage()
        total += self.coverage_bonus * (cov - self._cov)
        self._cov = cov
        return self.agent.policy_obs(), float(total), False, False, {}

    def _final_obs(self, obs):
        self.agent.obs = obs
        return self.agent.policy_obs()
