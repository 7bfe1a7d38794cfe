"""Rendering with pygame-ce, as Gymnasium's classic-control environments do.

pygame is imported on first use, so that the environment runs without it; a missing install
raises Gymnasium's ``DependencyNotInstalled`` with the command that fixes it. ``rgb_array``
draws on an off-screen surface and needs no display; ``human`` opens a window (headless machines
can set ``SDL_VIDEODRIVER=dummy``).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from multigoal_env.scenario import Scenario

__all__ = ["Renderer"]

_BACKGROUND = (250, 250, 250)
_SAFETY = (200, 70, 60)
_SAFETY_FILL = (240, 200, 195)
_RELEASE = (230, 150, 60)
_GOAL = (40, 150, 70)
_ROBOT = (40, 90, 200)
_ROBOT_SAFE = (150, 40, 150)  # the robot under the safe controller (mode 2)
_TRAIL = (120, 150, 220)
_VIOLATION = (220, 0, 0)
_TEXT = (30, 30, 30)


def _import_pygame() -> Any:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner on stdout
    try:
        import pygame
    except ImportError as error:
        raise DependencyNotInstalled(
            'pygame-ce is not installed, run `pip install "multigoal-unicycle[render]"` '
            "(or `pip install pygame-ce`)"
        ) from error
    return pygame


class Renderer:
    """Draws the goal, the obstacles with their ρ and R circles, the robot and its trail.

    :param render_mode: ``"rgb_array"`` or ``"human"``.
    :param size: side of the square frame [pixels].
    :param fps: frames per second in ``human`` mode.
    """

    def __init__(self, render_mode: str, *, size: int = 600, fps: float = 20.0) -> None:
        self.render_mode = render_mode
        self.size = size
        self.fps = fps
        self._pygame = _import_pygame()
        self._window: Any = None
        self._clock: Any = None
        self._font: Any = None
        self._view = (-3.0, -3.0, 6.0)  # x_min, y_min, side [m]

    def frame_view(self, scenario: Scenario, points: Any) -> None:
        """Fit the view to the goal, the release disks and the robot's ``points`` ``(x, y)``: its
        start at a reset, its whole path for a renderer made after the episode."""
        xs = [scenario.goal[0], *(float(p[0]) for p in points)]
        ys = [scenario.goal[1], *(float(p[1]) for p in points)]
        for cx, cy, _, big_r in scenario.rows:
            xs += (cx - big_r, cx + big_r)
            ys += (cy - big_r, cy + big_r)
        margin = 0.5
        side = max(max(xs) - min(xs), max(ys) - min(ys)) + 2.0 * margin
        cx, cy = 0.5 * (max(xs) + min(xs)), 0.5 * (max(ys) + min(ys))
        self._view = (cx - 0.5 * side, cy - 0.5 * side, side)

    def _to_screen(self, x: float, y: float) -> tuple[int, int]:
        x0, y0, side = self._view
        scale = self.size / side
        return round((x - x0) * scale), round(self.size - (y - y0) * scale)

    def _length(self, metres: float) -> int:
        return max(1, round(metres * self.size / self._view[2]))

    def render(
        self,
        scenario: Scenario,
        state: np.ndarray,
        trail: list,
        goal_tolerance: float,
        *,
        clearance: float | None = None,
        violation: bool = False,
        annotations: dict[str, Any] | None = None,
    ) -> np.ndarray | None:
        """Draw one frame: an ``(H, W, 3)`` ``uint8`` array in ``rgb_array`` mode, else None.

        :param clearance: the step's clearance [m], written in the overlay.
        :param violation: the step entered a safety disk: a red ring about the robot.
        :param annotations: more overlay lines (a shield writes its mode here); a ``"mode"`` of 2
            draws the robot in the safe controller's colour.
        """
        pygame = self._pygame
        canvas = pygame.Surface((self.size, self.size))
        canvas.fill(_BACKGROUND)
        for cx, cy, rho, big_r in scenario.rows:
            centre = self._to_screen(cx, cy)
            pygame.draw.circle(canvas, _SAFETY_FILL, centre, self._length(rho))
            pygame.draw.circle(canvas, _SAFETY, centre, self._length(rho), width=2)
            pygame.draw.circle(canvas, _RELEASE, centre, self._length(big_r), width=1)
        goal = self._to_screen(*scenario.goal)
        pygame.draw.circle(canvas, _GOAL, goal, max(3, self._length(goal_tolerance)), width=2)
        pygame.draw.line(canvas, _GOAL, (goal[0] - 6, goal[1]), (goal[0] + 6, goal[1]), 2)
        pygame.draw.line(canvas, _GOAL, (goal[0], goal[1] - 6), (goal[0], goal[1] + 6), 2)
        if len(trail) > 1:
            pygame.draw.lines(canvas, _TRAIL, False, [self._to_screen(x, y) for x, y in trail], 2)
        x, y, theta = (float(v) for v in state)
        robot = self._to_screen(x, y)
        radius = 7
        annotations = annotations or {}
        colour = _ROBOT_SAFE if annotations.get("mode") == 2 else _ROBOT
        pygame.draw.circle(canvas, colour, robot, radius)
        tip = (robot[0] + 2 * radius * math.cos(theta), robot[1] - 2 * radius * math.sin(theta))
        pygame.draw.line(canvas, colour, robot, tip, 3)
        if violation:
            pygame.draw.circle(canvas, _VIOLATION, robot, 2 * radius, width=3)
        lines = (
            []
            if clearance is None
            else [f"clearance {clearance:.3f} m" + ("  VIOLATION" if violation else "")]
        )
        lines += [f"{key} {value}" for key, value in annotations.items()]
        if lines:
            self._write(canvas, lines)

        if self.render_mode == "human":
            if self._window is None:
                pygame.display.init()  # only what is drawn: no pygame.init(), which opens audio
                self._window = pygame.display.set_mode((self.size, self.size))
                pygame.display.set_caption("MultigoalUnicycle")
                self._clock = pygame.time.Clock()
            self._window.blit(canvas, canvas.get_rect())
            pygame.event.pump()
            pygame.display.flip()
            self._clock.tick(self.fps)
            return None
        return np.ascontiguousarray(np.transpose(pygame.surfarray.pixels3d(canvas), (1, 0, 2)))

    def _write(self, canvas: Any, lines: list[str]) -> None:
        """The overlay: ``lines`` at the top left, in pygame's default font."""
        pygame = self._pygame
        if self._font is None:
            pygame.font.init()
            self._font = pygame.font.Font(None, 20)
        for k, line in enumerate(lines):
            canvas.blit(self._font.render(line, True, _TEXT), (8, 6 + 18 * k))

    def close(self) -> None:
        """Close the window, if one was opened."""
        if self._window is not None:
            self._pygame.display.quit()
            self._pygame.quit()
            self._window = None
