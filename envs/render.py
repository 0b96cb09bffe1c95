"""Drawing the env with pygame: pins by level, the finger's patch and its trail.

``rgb_array`` draws on an off-screen pygame Surface (works headless with
``SDL_VIDEODRIVER=dummy``); ``human`` blits the same picture to a window at ``render_fps``.
"""

from __future__ import annotations

import os

import numpy as np

PX_PER_PIN = 6  # chosen here: an 83 x 61 basisr grid becomes a 498 x 366 picture
_LEVEL_COLOURS = np.array([  # level 0 (hole) dark ... top level light; inactive = housing grey-blue
    [25, 25, 35], [70, 70, 80], [120, 110, 90], [200, 170, 90], [235, 200, 110], [255, 235, 160],
], dtype=np.uint8)
_INACTIVE = np.array([40, 48, 64], np.uint8)
_MOVING = np.array([220, 60, 60], np.uint8)


class Renderer:
    def __init__(self, env, human: bool = False):
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        if not human:
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        import pygame

        self.pg = pygame
        self.human = human
        spec = env.spec_device
        self.size = (spec.cols * PX_PER_PIN, spec.rows * PX_PER_PIN)
        n = spec.n_levels
        # spread the colour table over the device's levels
        idx = np.round(np.linspace(0, len(_LEVEL_COLOURS) - 1, n)).astype(int)
        self.colours = _LEVEL_COLOURS[idx]
        self.window = None
        self.clock = None
        if human:
            try:
                pygame.display.init()
                self.window = pygame.display.set_mode(self.size)
            except pygame.error as exc:
                from semsynth.errors import InputError

                raise InputError(f"render_mode 'human' needs a display ({exc}); use 'rgb_array' "
                                 "or set SDL_VIDEODRIVER=dummy") from None
            pygame.display.set_caption(f"SemSynth {env.task_name} on {spec.name}")
            self.clock = pygame.time.Clock()
        self.surface = pygame.Surface(self.size)

    def draw(self, env):
        pg = self.pg
        spec = env.spec_device
        pad = env._pad
        levels = env._levels_pad.reshape(env._hp, env._wp)[pad:pad + spec.rows, pad:pad + spec.cols]
        moving = env._moving_pad.reshape(env._hp, env._wp)[pad:pad + spec.rows, pad:pad + spec.cols]
        img = self.colours[np.clip(levels, 0, len(self.colours) - 1)]
        img[~env._active] = _INACTIVE
        img[moving] = _MOVING
        big = np.repeat(np.repeat(img, PX_PER_PIN, axis=0), PX_PER_PIN, axis=1)
        pg.surfarray.blit_array(self.surface, np.ascontiguousarray(big.transpose(1, 0, 2)))
        s = PX_PER_PIN / spec.pitch_mm
        if len(env.trail) > 1:
            pts = [(x * s, y * s) for x, y in env.trail[-400:]]
            pg.draw.lines(self.surface, (80, 200, 255), False, pts, 2)
        rc = env.felt_pins()
        r0, c0 = int(rc[0, 0]), int(rc[0, 1])
        k = env.k
        pg.draw.rect(self.surface, (80, 255, 120), pg.Rect(c0 * PX_PER_PIN, r0 * PX_PER_PIN,
                                                           k * PX_PER_PIN, k * PX_PER_PIN), 2)
        pg.draw.circle(self.surface, (255, 255, 255), (int(env.body.x * s), int(env.body.y * s)), 3)
        if self.human:
            pg.event.pump()
            self.window.blit(self.surface, (0, 0))
            pg.display.flip()
            self.clock.tick(env.metadata["render_fps"])
            return None
        return np.transpose(pg.surfarray.array3d(self.surface), (1, 0, 2)).copy()

    def close(self):
        if self.window is not None:
            self.pg.display.quit()
            self.window = None
