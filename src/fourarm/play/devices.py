"""Input devices as feet: a keyboard, a gamepad or a SpaceMouse sets where each foot wants the
platform to be (its equilibrium command, platform coordinates xi = x, y, pitch, roll, yaw; m
and rad), and a person's leg impedances (:func:`fourarm.operator.legs.legs`, the virtual
participant's) turn it into the forces and torques on the platform joints. The haptic
rendering therefore acts on the platforms as it would on real feet.

The mappings are pure functions of the device's readings (tested): :func:`keyboard_rates`,
:func:`gamepad_equilibrium`, :func:`spacemouse_equilibrium`. The device classes only read
hardware (pygame/SDL for keyboards and gamepads, hidapi for a SpaceMouse) and hold state;
:class:`ScriptedKeys` replays a file of timed key presses (tests, demonstrations).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fourarm.errors import ConfigError

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

DOFS = ("x", "y", "pitch", "roll", "yaw")
SIDES = ("left", "right")
# keyboard: (foot, dof, sign) per key; the foot's equilibrium moves at KEY_RATE while held
KEYMAP: dict[str, tuple[int, int, float]] = {
    "a": (0, 0, -1.0), "d": (0, 0, 1.0), "s": (0, 1, -1.0), "w": (0, 1, 1.0),
    "f": (0, 2, -1.0), "r": (0, 2, 1.0), "q": (0, 3, -1.0), "e": (0, 3, 1.0),
    "z": (0, 4, -1.0), "c": (0, 4, 1.0),
    "j": (1, 0, -1.0), "l": (1, 0, 1.0), "k": (1, 1, -1.0), "i": (1, 1, 1.0),
    "h": (1, 2, -1.0), "y": (1, 2, 1.0), "u": (1, 3, -1.0), "o": (1, 3, 1.0),
    "n": (1, 4, -1.0), "m": (1, 4, 1.0),
}
KEY_RATE = np.array((0.10, 0.10, math.radians(30), math.radians(30), math.radians(30)))
CENTRE_KEY, HELP_KEY, QUIT_KEY = "space", "tab", "escape"
REACH = 1.2  # a foot may aim this far past the platform's limit (pushing at the end stop)
HELP = """Keys (the focused fourarm window): left foot / right foot
  x (sideways)        a d   /  j l
  y (forward)         s w   /  k i
  pitch               f r   /  h y
  roll                q e   /  u o
  yaw                 z c   /  n m
  space: both feet back to the centre   tab: this help   escape: end the session
Gamepad: left stick x/y, right stick roll/pitch, triggers yaw; LB/RB select the foot (one pad),
  or pad 1 = left foot and pad 2 = right foot. SpaceMouse: push/tilt/twist the cap; its left
  button switches the foot (in C and C+F after the grasp one foot is all that is needed)."""


def keyboard_rates(pressed) -> np.ndarray:
    """(2, 5) rate of each foot's equilibrium (m/s, rad/s) for the set of held keys;
    opposite keys cancel."""
    rate = np.zeros((2, 5))
    for key in pressed:
        if key in KEYMAP:
            foot, dof, sign = KEYMAP[key]
            rate[foot, dof] += sign * KEY_RATE[dof]
    return rate


def clip_equilibrium(eq: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Each foot's equilibrium within REACH x the platform's joint limits (5,)."""
    bound = REACH * np.asarray(limit, dtype=float)
    return np.clip(eq, -bound, bound)


def gamepad_equilibrium(axes, foot: int, current: np.ndarray, limit: np.ndarray,
                        deadzone: float = 0.08) -> np.ndarray:
    """(2, 5) equilibrium from one gamepad's axes (SDL order: left x, left y, left trigger,
    right x, right y, right trigger; each in [-1, 1], triggers -1 at rest) driving ``foot``;
    the other foot keeps ``current``. Sticks are absolute (full deflection = the joint limit):
    left stick x/y, right stick roll (x) and pitch (y, up = +), triggers yaw (-/+)."""
    a = np.zeros(6)
    a[:min(6, len(axes))] = np.asarray(axes, dtype=float)[:6]
    stick = np.where(np.abs(a) < deadzone, 0.0, a)
    yaw = (a[5] + 1.0) / 2.0 - (a[2] + 1.0) / 2.0  # right trigger +, left trigger -
    frac = np.array((stick[0], -stick[1], -stick[4], stick[3], yaw))
    eq = np.array(current, dtype=float)
    eq[foot] = np.clip(frac, -1.0, 1.0) * np.asarray(limit, dtype=float)
    return eq


def spacemouse_equilibrium(motion, foot: int, current: np.ndarray, limit: np.ndarray,
                           full_scale: float = 350.0) -> np.ndarray:
    """(2, 5) equilibrium from a SpaceMouse's six axes (tx, ty, tz, rx, ry, rz, raw counts,
    ±350 at full deflection) driving ``foot``: tx -> x, ty -> y, rx -> pitch, ry -> roll,
    rz -> yaw; the other foot keeps ``current``; tz is not used (a foot has no heave)."""
    m = np.clip(np.asarray(motion, dtype=float) / full_scale, -1.0, 1.0)
    eq = np.array(current, dtype=float)
    eq[foot] = np.array((m[0], m[1], m[3], m[4], m[5])) * np.asarray(limit, dtype=float)
    return eq


# ------------------------------------------------------------------ sources


@dataclass
class ScriptedKeys:
    """Timed key presses from a file: one event per line, ``<t_s> <key> down|up``, ``#``
    comments. :meth:`held_at` gives the keys held at a trial time."""

    events: list = field(default_factory=list)  # (t_s, key, down)
    _next: int = 0
    _held: set = field(default_factory=set)

    @classmethod
    def from_file(cls, path: Path) -> ScriptedKeys:
        events = []
        try:
            lines = Path(path).read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"--keys {path}: cannot read ({exc})") from None
        for n, line in enumerate(lines, 1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            parts = text.split()
            try:
                t, key, what = float(parts[0]), parts[1].lower(), parts[2].lower()
                if what not in ("down", "up") or not math.isfinite(t):
                    raise ValueError
            except (ValueError, IndexError):
                raise ConfigError(f"--keys {path}: line {n}: expected '<t_s> <key> down|up', "
                                  f"got {text!r}") from None
            events.append((t, key, what == "down"))
        events.sort(key=lambda e: e[0])
        return cls(events)

    def held_at(self, t_s: float) -> set:
        while self._next < len(self.events) and self.events[self._next][0] <= t_s:
            _, key, down = self.events[self._next]
            (self._held.add if down else self._held.discard)(key)
            self._next += 1
        return set(self._held)

    @property
    def finished(self) -> bool:
        return self._next >= len(self.events)


def _pygame():
    try:
        import pygame
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ConfigError(f"pygame is not available ({exc})") from None
    return pygame


class PygameInput:
    """The control window (pygame/SDL): held keys, gamepads and their rumble. Its window shows
    the help and the state text (the 3D view is MuJoCo's viewer)."""

    def __init__(self, want_gamepad: bool):
        pg = _pygame()
        self.pg = pg
        pg.display.init()
        pg.joystick.init()
        self.pads = [pg.joystick.Joystick(k) for k in range(pg.joystick.get_count())]
        if want_gamepad and not self.pads:
            pg.quit()
            raise ConfigError("--device gamepad: no gamepad found (SDL sees none); found: "
                              + (", ".join(list_devices()) or "keyboard only"))
        self.screen = pg.display.set_mode((620, 420))
        pg.display.set_caption("fourarm play: controls (focus this window for the keys)")
        pg.font.init()
        self.font = pg.font.SysFont("monospace", 13)
        self.held: set = set()
        self.quit = False
        self.help = True
        self.centre = False
        self.foot = 1  # the gamepad's foot when one pad drives both
        self.button_switch = False

    def poll(self) -> None:
        pg = self.pg
        for ev in pg.event.get():
            if ev.type == pg.QUIT:
                self.quit = True
            elif ev.type in (pg.KEYDOWN, pg.KEYUP):
                name = pg.key.name(ev.key)
                if ev.type == pg.KEYDOWN:
                    if name == QUIT_KEY:
                        self.quit = True
                    elif name == HELP_KEY:
                        self.help = not self.help
                    elif name == CENTRE_KEY:
                        self.centre = True
                    self.held.add(name)
                else:
                    self.held.discard(name)
            elif ev.type == pg.JOYBUTTONDOWN and len(self.pads) == 1:
                if ev.button in (4, 5):  # LB / RB select the foot
                    self.foot = ev.button - 4

    def pad_axes(self, k: int) -> list[float]:
        js = self.pads[k]
        return [js.get_axis(a) for a in range(js.get_numaxes())]

    def rumble(self, strength: float) -> None:
        """Rumble every pad with ``strength`` in [0, 1] (where SDL supports it)."""
        s = float(min(max(strength, 0.0), 1.0))
        for js in self.pads:
            try:
                js.rumble(s, s, 100) if s > 0.02 else js.stop_rumble()
            except Exception:  # noqa: BLE001 - rumble is optional on a pad
                pass

    def show(self, text: str) -> None:
        pg = self.pg
        self.screen.fill((20, 22, 28))
        body = (HELP + "\n\n" if self.help else "") + text
        for n, line in enumerate(body.splitlines()):
            self.screen.blit(self.font.render(line, True, (220, 220, 220)), (8, 6 + 15 * n))
        pg.display.flip()

    def close(self) -> None:
        self.pg.quit()


SPACEMOUSE_VENDORS = (0x046D, 0x256F)  # 3Dconnexion devices (Logitech-era and own ID)


class SpaceMouse:
    """A 3Dconnexion SpaceMouse over hidapi (six axes, two buttons)."""

    def __init__(self):
        import hid

        found = [d for d in hid.enumerate() if d.get("vendor_id") in SPACEMOUSE_VENDORS
                 and "space" in (d.get("product_string") or "").lower()]
        if not found:
            raise ConfigError("--device spacemouse: no SpaceMouse found (hidapi sees none); "
                              "found: " + (", ".join(list_devices()) or "keyboard only"))
        self.dev = hid.device()
        self.dev.open_path(found[0]["path"])
        self.dev.set_nonblocking(True)
        self.motion = np.zeros(6)
        self.foot = 1
        self._buttons = 0

    def poll(self) -> None:
        while True:
            data = self.dev.read(13)
            if not data:
                return
            rid, b = data[0], bytes(data[1:])
            vals = np.frombuffer(b[: (len(b) // 2) * 2], dtype="<i2").astype(float)
            if rid == 1 and len(vals) >= 6:
                self.motion[:] = vals[:6]
            elif rid == 1 and len(vals) >= 3:
                self.motion[:3] = vals[:3]
            elif rid == 2 and len(vals) >= 3:
                self.motion[3:] = vals[:3]
            elif rid == 3:
                buttons = b[0] if b else 0
                if buttons & 1 and not self._buttons & 1:
                    self.foot = 1 - self.foot
                self._buttons = buttons

    def close(self) -> None:
        self.dev.close()


def list_devices() -> list[str]:
    """The input devices this machine shows (gamepads through SDL, HID devices of the known
    SpaceMouse vendors); never raises."""
    names = []
    try:
        pg = _pygame()
        pg.joystick.init()
        names += [f"gamepad '{pg.joystick.Joystick(k).get_name()}'"
                  for k in range(pg.joystick.get_count())]
    except Exception:  # noqa: BLE001 - listing is best effort
        pass
    try:
        import hid

        names += [f"hid '{d.get('product_string')}'" for d in hid.enumerate()
                  if d.get("vendor_id") in SPACEMOUSE_VENDORS]
    except Exception:  # noqa: BLE001
        pass
    return names
