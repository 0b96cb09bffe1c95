"""Gymnasium environments in which explorer agents read the synthesized tactile scene by touch.

Ids (``gymnasium.make(ID, **kwargs)``)::

    SemSynth/TactileExplore-v0    SemSynth/TactileExplore-Discrete-v0
    SemSynth/TactileLocate-v0     SemSynth/TactileLocate-Discrete-v0
    SemSynth/TactileIdentify-v0   SemSynth/TactileIdentify-Discrete-v0
    SemSynth/TactileSurvey-v0     SemSynth/TactileSurvey-Discrete-v0

The ``-Discrete`` ids take ``Discrete(5 + n_answers)`` actions (four moves, stay, the answers);
the others a ``Box(3)`` (velocity plus an encoded answer); see :mod:`envs.core`. Options are
make kwargs: ``label_set``, ``device``, ``finger``, ``scene`` ("procedural", a folder with
pins.npy + scene.json, or a depth frame), ``time_budget_s`` (default 30), ``dynamics``,
``layout``, ``scene_update_s``, ``render_mode`` and the task's own (``target``, ``p_absent``,
``radius_mm``, ``start_jitter_mm``).

Registration: importing this package registers the ids (``register_envs``). Gymnasium 0.26-0.29
also loads it through the ``gymnasium.envs`` entry point in pyproject.toml (name ``__root__``:
no namespace is forced, the ids keep their own ``SemSynth/``). Gymnasium 1.x dropped entry-point
plugins, so ``gymnasium.make("envs:SemSynth/TactileExplore-v0")`` (gymnasium's module-prefix
syntax) or ``import envs`` first; the ``semsynth`` install also adds a startup hook
(:mod:`envs._autoregister`) so that a bare ``gymnasium.make("SemSynth/...")`` works.
"""

from __future__ import annotations

TASKS: dict[str, str] = {
    "Explore": "envs.tasks:ExploreEnv",
    "Locate": "envs.tasks:LocateEnv",
    "Identify": "envs.tasks:IdentifyEnv",
    "Survey": "envs.tasks:SurveyEnv",
}
ENV_IDS: tuple[str, ...] = tuple(
    f"SemSynth/Tactile{task}{suffix}-v0" for task in TASKS for suffix in ("", "-Discrete")
)


def register_envs() -> None:
    """Register every SemSynth id with gymnasium (idempotent: ids already there are kept)."""
    from gymnasium.envs.registration import register, registry

    for task, entry in TASKS.items():
        for suffix, kwargs in (("", {}), ("-Discrete", {"discrete": True})):
            env_id = f"SemSynth/Tactile{task}{suffix}-v0"
            if env_id in registry:
                continue
            # No max_episode_steps: the env truncates itself at its simulated time budget.
            register(id=env_id, entry_point=entry, kwargs=dict(kwargs), disable_env_checker=False)


register_envs()

__all__ = ["ENV_IDS", "TASKS", "register_envs"]
