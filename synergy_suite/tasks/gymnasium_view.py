"""A Gymnasium view of any task, through Farama's shimmy (DmControlCompatibilityV0).

    from synergy_suite.tasks import gymnasium_view
    env = gymnasium_view.make("relocate_flashlight")  # or .wrap(any composer env)
    obs, info = env.reset(seed=0); obs, reward, terminated, truncated, info = env.step(a)

Observations are a Dict space of the task's observables; actions the task's action
space in [-1, 1]. The time limit ends an episode as a truncation, since the task
never terminates one early.
"""

from typing import Optional


def wrap(env, render_mode: Optional[str] = None, camera: str = "fixed",
         width: int = 640, height: int = 480):
    """The Gymnasium environment of a composer environment (`tasks.load`, or
    `tasks.environment.make(Relocate(prop=...))` for a prop of your own)."""
    from shimmy import DmControlCompatibilityV0  # imported on use: dm_env users skip it

    return DmControlCompatibilityV0(
        env, render_mode=render_mode,
        render_kwargs=dict(camera_id=camera, width=width, height=height))


def make(name: str, render_mode: Optional[str] = None, **task_kwargs):
    """The Gymnasium environment of a registered task (task_kwargs as in tasks.load)."""
    from synergy_suite import tasks

    return wrap(tasks.load(name, **task_kwargs), render_mode=render_mode)


__all__ = ["make", "wrap"]
