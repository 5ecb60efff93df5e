"""Headless offscreen rendering for the MuJoCo envs (robosuite and MetaWorld), for ``render_mode="rgb_array"``.

MuJoCo picks its OpenGL backend from the ``MUJOCO_GL`` environment variable when it first makes a GL context:
``egl`` renders offscreen without a display (on a GPU through its EGL driver; without one through Mesa's software
rasterizer, e.g. ``libegl1`` + ``libgl1-mesa-dri`` on Debian/Ubuntu), ``osmesa`` through OSMesa (``libosmesa6``),
``glfw`` needs a display. The envs choose ``egl`` unless ``MUJOCO_GL`` is already set, so a user who sets it (before
the first env renders) keeps their choice; robosuite makes the same choice on Linux.
"""

from __future__ import annotations

import os

DEFAULT_GL = "egl"


def headless_gl() -> str:
    """Select the headless backend unless the user chose one; return the backend in use.

    >>> import os
    >>> headless_gl() == os.environ["MUJOCO_GL"]
    True
    """
    return os.environ.setdefault("MUJOCO_GL", DEFAULT_GL)


def prepare_render(env: str, render_mode: str | None, render_size: int) -> None:
    """A MuJoCo env's render options checked (mode, size), and the headless backend chosen when it will render.

    >>> prepare_render("falcon/Lift-v0", None, 0)
    Traceback (most recent call last):
    ...
    ValueError: render_size must be positive, got 0
    """
    check_render_mode(env, render_mode)
    if render_size < 1:
        raise ValueError(f"render_size must be positive, got {render_size}")
    if render_mode is not None:
        headless_gl()


def check_render_mode(env: str, render_mode: str | None, supported: tuple[str, ...] = ("rgb_array",)) -> None:
    """Refuse a render mode the env does not have, naming the ones it has.

    >>> check_render_mode("falcon/Lift-v0", "human")
    Traceback (most recent call last):
    ...
    ValueError: falcon/Lift-v0 renders only ['rgb_array'] (headless, MUJOCO_GL=egl by default); got render_mode='human'
    """
    if render_mode is not None and render_mode not in supported:
        raise ValueError(
            f"{env} renders only {list(supported)} (headless, MUJOCO_GL={DEFAULT_GL} by default); "
            f"got render_mode={render_mode!r}"
        )
