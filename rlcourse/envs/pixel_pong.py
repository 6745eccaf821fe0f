"""A Pong-like game in numpy with Atari Pong's screen layout and palette: ``rlcourse/PixelPong-v0``."""

from __future__ import annotations

import operator
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlcourse.envs.validation import checked_reset_options

# Atari Pong's screen: 210 rows x 160 columns, RGB, and its colours.
SCREEN_HEIGHT = 210
SCREEN_WIDTH = 160
BACKGROUND_COLOR = (144, 72, 17)
WALL_COLOR = (236, 236, 236)
BALL_COLOR = (236, 236, 236)
AGENT_COLOR = (92, 186, 92)  # the right paddle, green as in Atari Pong
OPPONENT_COLOR = (213, 130, 74)  # the left paddle, orange as in Atari Pong

# Rows 24..33 and 194..209 are the white walls; the ball plays in rows 34..193.
TOP_WALL_ROWS = (24, 34)
BOTTOM_WALL_ROWS = (194, 210)
FIELD_TOP = 34
FIELD_BOTTOM = 194  # first row below the field
BALL_WIDTH, BALL_HEIGHT = 2, 4
PADDLE_WIDTH = 4
AGENT_PADDLE_X = 140  # columns 140..143, as in Atari Pong
OPPONENT_PADDLE_X = 16  # columns 16..19
SERVE_X = 79.0

# ALE Pong's minimal action set: NOOP, FIRE, RIGHT (up), LEFT (down), RIGHTFIRE, LEFTFIRE.
ACTION_MEANINGS = ("NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE")
PADDLE_DIRECTION = (0, 0, -1, 1, -1, 1)  # -1 moves the paddle up the screen
SERVE_MODES = ("random", "agent", "loser", "winner")

# A 3x5 font for the score digits (drawn 4x larger at the top of the screen, as Atari does).
_DIGIT_ROWS = {
    0: ("111", "101", "101", "101", "111"),
    1: ("010", "110", "010", "010", "111"),
    2: ("111", "001", "111", "100", "111"),
    3: ("111", "001", "111", "001", "111"),
    4: ("101", "101", "111", "001", "001"),
    5: ("111", "100", "111", "001", "111"),
    6: ("111", "100", "111", "101", "111"),
    7: ("111", "001", "001", "001", "001"),
    8: ("111", "101", "111", "101", "111"),
    9: ("111", "101", "111", "001", "111"),
}
_DIGIT_SCALE = 4
_SCORE_TOP = 2
_OPPONENT_SCORE_X = 28
_AGENT_SCORE_X = 108


class PixelPongEnv(gym.Env):
    r"""
    ## Description
    A Pong-like game written in numpy that draws Atari Pong's screen: the same 210x160 RGB
    layout, the same colours, the agent's green paddle on the right at columns 140-143, a
    built-in orange opponent on the left at columns 16-19, white walls at the top and bottom
    and the score above them. The classic Pong preprocessing (crop rows 35:195, every second
    pixel of channel 0, erase the background values 144 and 109) applies unchanged, and the
    actions have ALE Pong's meanings, so an agent written for this game also drives
    `ALE/Pong-v5`. It is written for speed (numpy, no emulator): lesson 01 times it.

    The ball bounces off the walls and the paddles. Where it hits a paddle sets its new
    angle (the edges send it steep, the centre flat), plus a little noise; each paddle hit
    speeds it up until `max_ball_speed`. The opponent follows the ball at `opponent_speed`
    pixels per step, so steep and fast balls get past it. A scripted agent that keeps its
    paddle on the ball wins most points; a random one loses nearly all.

    ## Action Space
    The action space is `Discrete(6)`, ALE Pong's minimal action set (FIRE does nothing:
    the ball is served automatically).

    | Num | Action    | Effect                                  |
    |-----|-----------|-----------------------------------------|
    | 0   | NOOP      | the paddle stays                        |
    | 1   | FIRE      | the paddle stays                        |
    | 2   | RIGHT     | the paddle moves up `agent_speed` px    |
    | 3   | LEFT      | the paddle moves down `agent_speed` px  |
    | 4   | RIGHTFIRE | as RIGHT                                |
    | 5   | LEFTFIRE  | as LEFT                                 |

    ## Observation Space
    The observation is the screen: `Box(0, 255, (210, 160, 3), uint8)`, RGB, as in
    `ALE/Pong-v5` with `obs_type="rgb"`.

    | Rows    | Columns | What                                                          | Colour (RGB)    |
    |---------|---------|---------------------------------------------------------------|-----------------|
    | 0-23    | all     | the scores: the opponent's at left, the agent's at right      | paddle colours  |
    | 24-33   | all     | top wall                                                      | (236, 236, 236) |
    | 34-193  | all     | the field, background                                         | (144, 72, 17)   |
    | 34-193  | 16-19   | the opponent's paddle, 16 rows tall                           | (213, 130, 74)  |
    | 34-193  | 140-143 | the agent's paddle, `agent_paddle_height` rows tall           | (92, 186, 92)   |
    | 34-193  | any     | the ball, 2 columns x 4 rows                                  | (236, 236, 236) |
    | 194-209 | all     | bottom wall                                                   | (236, 236, 236) |

    `info` holds `"agent_score"` and `"opponent_score"`, the points each side has so far.

    ## Rewards
    +1 when the ball gets past the opponent, -1 when it gets past the agent, 0 otherwise. The
    return of a whole game is the agent's points minus the opponent's, from -21 to +21 with
    the default `points_to_win`.

    ## Starting State
    Both paddles start at the middle of the field. Each point starts with a serve from the
    middle column (x = 79) at a row drawn uniformly over the field, moving at `ball_speed`
    px per step across and up to as much up or down (uniform). By default every serve goes
    to the agent (`serve`), so each point starts with a ball to return. All randomness comes
    from `self.np_random`: the same seed and the same actions give the same game.

    ## Episode End
    ### Termination
    The game ends when one side reaches `points_to_win` points.

    ### Truncation
    The game is cut off after `max_episode_steps` steps (a rally can in principle go on for
    ever). Through `gymnasium.make(..., max_episode_steps=n)` Gymnasium's `TimeLimit` wrapper
    takes the argument instead, with the same effect (the env's own cap stays at 10,000).

    ## Arguments
    Pass them to `gymnasium.make("rlcourse/PixelPong-v0", ...)` or to the class.

    | Parameter             | Type      | Default    | Description                                                                 |
    |-----------------------|-----------|------------|-----------------------------------------------------------------------------|
    | `points_to_win`       | **int**   | `21`       | the game ends when one side has this many points                            |
    | `opponent_speed`      | **float** | `2.0`      | the opponent's top paddle speed, px per step (its skill; 0 = it never moves) |
    | `agent_speed`         | **float** | `4.0`      | how far one RIGHT/LEFT action moves the agent's paddle, px                  |
    | `agent_paddle_height` | **int**   | `16`       | the agent's paddle height, px (the opponent's is always 16)                 |
    | `ball_speed`          | **float** | `3.0`      | the serve's speed across the field, px per step                             |
    | `ball_speedup`        | **float** | `1.05`     | factor on the ball's speed at each paddle hit                               |
    | `max_ball_speed`      | **float** | `6.0`      | the ball's top speed across the field, px per step (at most 12)            |
    | `bounce_noise`        | **float** | `2.0`      | standard deviation of the noise added to the ball's vertical speed at each paddle hit, px per step |
    | `serve`               | **str**   | `"agent"`  | who the ball is served to: `"random"`, `"agent"`, `"loser"` (of the last point) or `"winner"` |
    | `max_episode_steps`   | **int**   | `10000`    | truncate the game after this many steps                                     |
    | `render_mode`         | **str**   | `None`     | `"rgb_array"`: `render()` returns the screen                                |

    ## Version History
    * v0: initial version.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        points_to_win: int = 21,
        opponent_speed: float = 2.0,
        agent_speed: float = 4.0,
        agent_paddle_height: int = 16,
        ball_speed: float = 3.0,
        ball_speedup: float = 1.05,
        max_ball_speed: float = 6.0,
        bounce_noise: float = 2.0,
        serve: str = "agent",
        max_episode_steps: int = 10_000,
        render_mode: str | None = None,
    ) -> None:
        if int(points_to_win) < 1:
            raise ValueError(f"points_to_win must be at least 1, got {points_to_win!r}")
        if not 4 <= int(agent_paddle_height) <= FIELD_BOTTOM - FIELD_TOP:
            raise ValueError(
                f"agent_paddle_height must be between 4 and {FIELD_BOTTOM - FIELD_TOP} px, "
                f"got {agent_paddle_height!r}"
            )
        for name, value in (("opponent_speed", opponent_speed), ("agent_speed", agent_speed)):
            if value < 0:
                raise ValueError(f"{name} must be 0 or more px per step, got {value!r}")
        if not 0 < ball_speed <= max_ball_speed:
            raise ValueError(
                f"need 0 < ball_speed <= max_ball_speed, got ball_speed={ball_speed!r}, "
                f"max_ball_speed={max_ball_speed!r}"
            )
        if max_ball_speed > PADDLE_WIDTH + 8:
            raise ValueError(f"max_ball_speed must be at most 12 px per step, got {max_ball_speed!r}")
        if ball_speedup < 1:
            raise ValueError(f"ball_speedup must be 1 or more, got {ball_speedup!r}")
        if bounce_noise < 0:
            raise ValueError(f"bounce_noise must be 0 or more, got {bounce_noise!r}")
        if serve not in SERVE_MODES:
            raise ValueError(f"serve must be one of {SERVE_MODES}, got {serve!r}")
        if int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps must be at least 1, got {max_episode_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )

        self.points_to_win = int(points_to_win)
        self.opponent_speed = float(opponent_speed)
        self.agent_speed = float(agent_speed)
        self.agent_paddle_height = int(agent_paddle_height)
        self.ball_speed = float(ball_speed)
        self.ball_speedup = float(ball_speedup)
        self.max_ball_speed = float(max_ball_speed)
        self.bounce_noise = float(bounce_noise)
        self.serve = serve
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = render_mode

        self.action_space = spaces.Discrete(len(ACTION_MEANINGS))
        self.observation_space = spaces.Box(0, 255, (SCREEN_HEIGHT, SCREEN_WIDTH, 3), np.uint8)

        self._background = np.array(BACKGROUND_COLOR, np.uint8)
        self._ball_color = np.array(BALL_COLOR, np.uint8)
        self._agent_color = np.array(AGENT_COLOR, np.uint8)
        self._opponent_color = np.array(OPPONENT_COLOR, np.uint8)
        self._screen = np.empty((SCREEN_HEIGHT, SCREEN_WIDTH, 3), np.uint8)
        self._started = False

    def get_action_meanings(self) -> list[str]:
        """The names of the actions, as ALE's ``env.unwrapped.get_action_meanings()``."""
        return list(ACTION_MEANINGS)

    # ---- game state ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        checked_reset_options(options, type(self).__name__)
        super().reset(seed=seed)
        self.agent_score = 0
        self.opponent_score = 0
        self.steps = 0
        self.agent_y = (FIELD_TOP + FIELD_BOTTOM - self.agent_paddle_height) / 2
        self.opponent_y = (FIELD_TOP + FIELD_BOTTOM - 16) / 2
        self._serve(toward_agent=bool(self.np_random.integers(2)) if self.serve != "agent" else True)
        self._draw_full_screen()
        self._started = True
        return self._screen.copy(), self._info()

    def _serve(self, toward_agent: bool) -> None:
        rng = self.np_random
        self.ball_x = SERVE_X
        self.ball_y = FIELD_TOP + float(rng.uniform(0.0, FIELD_BOTTOM - FIELD_TOP - BALL_HEIGHT))
        self.ball_vx = self.ball_speed if toward_agent else -self.ball_speed
        self.ball_vy = float(rng.uniform(-1.0, 1.0)) * self.ball_speed

    def _bounce_off_paddle(self, paddle_y: float, paddle_height: int) -> float:
        """New vertical speed for a ball hitting a paddle whose top row is ``paddle_y``."""
        offset = (self.ball_y + BALL_HEIGHT / 2 - paddle_y - paddle_height / 2) / (
            paddle_height / 2 + BALL_HEIGHT / 2
        )
        speed = min(abs(self.ball_vx) * self.ball_speedup, self.max_ball_speed)
        self.ball_vx = speed if self.ball_vx < 0 else -speed
        vertical = offset * speed + self.bounce_noise * float(self.np_random.standard_normal())
        return max(-1.5 * speed, min(1.5 * speed, vertical))

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        try:
            if isinstance(action, (bool, np.bool_)):  # True would index FIRE
                raise TypeError
            action = operator.index(action)  # ints, numpy ints, 0-d integer arrays
            if action < 0:
                raise IndexError
            direction = PADDLE_DIRECTION[action]
        except (IndexError, TypeError):
            raise ValueError(
                f"action must be an int in 0..{len(ACTION_MEANINGS) - 1} "
                f"({', '.join(ACTION_MEANINGS)}), got {action!r}"
            ) from None

        # The agent's paddle.
        agent_height = self.agent_paddle_height
        agent_y = self.agent_y + direction * self.agent_speed
        if agent_y < FIELD_TOP:
            agent_y = FIELD_TOP
        elif agent_y > FIELD_BOTTOM - agent_height:
            agent_y = FIELD_BOTTOM - agent_height
        self.agent_y = agent_y

        # The opponent follows the ball's centre with its paddle's centre, at limited speed.
        ball_y = self.ball_y
        opponent_y = self.opponent_y
        speed = self.opponent_speed
        gap = ball_y + (BALL_HEIGHT / 2 - 8) - opponent_y
        opponent_y += speed if gap > speed else -speed if gap < -speed else gap
        if opponent_y < FIELD_TOP:
            opponent_y = FIELD_TOP
        elif opponent_y > FIELD_BOTTOM - 16:
            opponent_y = FIELD_BOTTOM - 16
        self.opponent_y = opponent_y

        # The ball, with walls.
        old_x = self.ball_x
        x = old_x + self.ball_vx
        y = ball_y + self.ball_vy
        if y < FIELD_TOP:
            y = 2 * FIELD_TOP - y
            self.ball_vy = -self.ball_vy
        elif y > FIELD_BOTTOM - BALL_HEIGHT:
            y = 2 * (FIELD_BOTTOM - BALL_HEIGHT) - y
            self.ball_vy = -self.ball_vy
        self.ball_y = y

        # The paddles: a hit when the ball's front edge crosses the paddle's face this step.
        reward = 0
        if self.ball_vx > 0:
            if old_x + BALL_WIDTH <= AGENT_PADDLE_X < x + BALL_WIDTH and agent_y - BALL_HEIGHT < y < agent_y + agent_height:
                x = 2 * (AGENT_PADDLE_X - BALL_WIDTH) - x
                self.ball_vy = self._bounce_off_paddle(agent_y, agent_height)
            elif x >= SCREEN_WIDTH - BALL_WIDTH:
                reward = -1
        else:
            face = OPPONENT_PADDLE_X + PADDLE_WIDTH
            if x < face <= old_x and opponent_y - BALL_HEIGHT < y < opponent_y + 16:
                x = 2 * face - x
                self.ball_vy = self._bounce_off_paddle(opponent_y, 16)
            elif x <= 0:
                reward = 1
        self.ball_x = x

        terminated = False
        if reward:
            if reward > 0:
                self.agent_score += 1
            else:
                self.opponent_score += 1
            terminated = max(self.agent_score, self.opponent_score) >= self.points_to_win
            if self.serve == "random":
                toward_agent = bool(self.np_random.integers(2))
            else:
                toward_agent = {"agent": True, "loser": reward < 0, "winner": reward > 0}[self.serve]
            self._serve(toward_agent)
            self._draw_scores()
        self.steps += 1
        truncated = not terminated and self.steps >= self.max_episode_steps
        self._draw_moving_parts()
        return (
            self._screen.copy(),
            float(reward),
            terminated,
            truncated,
            {"agent_score": self.agent_score, "opponent_score": self.opponent_score},
        )

    def _info(self) -> dict[str, int]:
        return {"agent_score": self.agent_score, "opponent_score": self.opponent_score}

    def render(self):
        if self.render_mode == "rgb_array":
            if not self._started:
                raise RuntimeError("call reset() before render()")
            return self._screen.copy()
        return None

    # ---- drawing: only the small rectangles that moved are redrawn ---------------------
    def _draw_full_screen(self) -> None:
        screen = self._screen
        screen[:] = self._background
        screen[TOP_WALL_ROWS[0] : TOP_WALL_ROWS[1]] = WALL_COLOR
        screen[BOTTOM_WALL_ROWS[0] : BOTTOM_WALL_ROWS[1]] = WALL_COLOR
        # Sprites on a margin of background, so that one copy both erases the old position
        # and draws the new one when an object moves by less than the margin.
        self._paddle_margin = int(np.ceil(max(self.agent_speed, self.opponent_speed))) + 1
        self._agent_sprite = self._sprite(self.agent_paddle_height, PADDLE_WIDTH, self._paddle_margin, 0, self._agent_color)
        self._opponent_sprite = self._sprite(16, PADDLE_WIDTH, self._paddle_margin, 0, self._opponent_color)
        self._ball_margin = int(np.ceil(1.5 * self.max_ball_speed + 3 * self.bounce_noise)) + 2
        self._ball_sprite = self._sprite(BALL_HEIGHT, BALL_WIDTH, self._ball_margin, self._ball_margin, self._ball_color)
        self._drawn_agent_y = int(self.agent_y)
        self._drawn_opponent_y = int(self.opponent_y)
        self._drawn_ball = (int(self.ball_x), int(self.ball_y))
        self._fill(self._drawn_agent_y, AGENT_PADDLE_X, self.agent_paddle_height, PADDLE_WIDTH, self._agent_color)
        self._fill(self._drawn_opponent_y, OPPONENT_PADDLE_X, 16, PADDLE_WIDTH, self._opponent_color)
        self._fill(self._drawn_ball[1], self._drawn_ball[0], BALL_HEIGHT, BALL_WIDTH, self._ball_color)
        self._draw_scores()

    def _sprite(self, height: int, width: int, row_margin: int, col_margin: int, color: np.ndarray) -> np.ndarray:
        sprite = np.empty((height + 2 * row_margin, width + 2 * col_margin, 3), np.uint8)
        sprite[:] = self._background
        sprite[row_margin : row_margin + height, col_margin : col_margin + width] = color
        return sprite

    def _fill(self, row: int, col: int, height: int, width: int, color: np.ndarray) -> None:
        self._screen[row : row + height, max(col, 0) : max(col + width, 0)] = color

    def _draw_moving_parts(self) -> None:
        screen = self._screen
        ball_x, ball_y = int(self.ball_x), int(self.ball_y)
        agent_y, opponent_y = int(self.agent_y), int(self.opponent_y)
        old_x, old_y = self._drawn_ball
        left, right = min(old_x, ball_x), max(old_x, ball_x) + BALL_WIDTH
        top, bottom = min(old_y, ball_y), max(old_y, ball_y) + BALL_HEIGHT
        full_agent = full_opponent = False
        m = self._ball_margin
        ball_drawn = (
            right <= AGENT_PADDLE_X
            and left >= OPPONENT_PADDLE_X + PADDLE_WIDTH
            and right - left <= m + BALL_WIDTH
            and bottom - top <= m + BALL_HEIGHT
        )
        if ball_drawn:
            # The common case, away from the paddles: one copy erases and draws the ball.
            screen[top:bottom, left:right] = self._ball_sprite[
                m + top - ball_y : m + bottom - ball_y, m + left - ball_x : m + right - ball_x
            ]
        else:
            self._fill(old_y, old_x, BALL_HEIGHT, BALL_WIDTH, self._background)
            # Erasing the ball may have erased part of a paddle it was passing over.
            full_agent = old_x + BALL_WIDTH > AGENT_PADDLE_X and old_x < AGENT_PADDLE_X + PADDLE_WIDTH
            full_opponent = old_x + BALL_WIDTH > OPPONENT_PADDLE_X and old_x < OPPONENT_PADDLE_X + PADDLE_WIDTH
        self._drawn_ball = (ball_x, ball_y)
        m = self._paddle_margin
        drawn = self._drawn_agent_y
        if agent_y != drawn or full_agent:
            top, bottom = min(drawn, agent_y), max(drawn, agent_y) + self.agent_paddle_height
            screen[top:bottom, AGENT_PADDLE_X : AGENT_PADDLE_X + PADDLE_WIDTH] = self._agent_sprite[
                m + top - agent_y : m + bottom - agent_y
            ]
            self._drawn_agent_y = agent_y
        drawn = self._drawn_opponent_y
        if opponent_y != drawn or full_opponent:
            top, bottom = min(drawn, opponent_y), max(drawn, opponent_y) + 16
            screen[top:bottom, OPPONENT_PADDLE_X : OPPONENT_PADDLE_X + PADDLE_WIDTH] = self._opponent_sprite[
                m + top - opponent_y : m + bottom - opponent_y
            ]
            self._drawn_opponent_y = opponent_y
        if not ball_drawn:  # last, so that it shows over a paddle it passes
            self._fill(ball_y, ball_x, BALL_HEIGHT, BALL_WIDTH, self._ball_color)

    def _draw_scores(self) -> None:
        self._screen[: TOP_WALL_ROWS[0]] = self._background
        for score, left, color in (
            (self.opponent_score, _OPPONENT_SCORE_X, self._opponent_color),
            (self.agent_score, _AGENT_SCORE_X, self._agent_color),
        ):
            digits = str(score)
            # Right-align in a two-digit slot, as Atari does.
            left += (2 - len(digits)) * 4 * _DIGIT_SCALE
            for digit in digits:
                for r, row in enumerate(_DIGIT_ROWS[int(digit)]):
                    for c, lit in enumerate(row):
                        if lit == "1":
                            self._fill(
                                _SCORE_TOP + r * _DIGIT_SCALE,
                                left + c * _DIGIT_SCALE,
                                _DIGIT_SCALE,
                                _DIGIT_SCALE,
                                color,
                            )
                left += 4 * _DIGIT_SCALE
