"""Regenerates tests/data/uf_grasp_lift.keys: the default virtual participant plays U+F through
the keyboard (its feet's equilibrium commands quantised to held keys at the keyboard's rate),
and every key press and release is written with its trial time. Replayed through
``fourarm play --keys`` the file gives the same trial (the test checks sub-tasks 1-2).

    uv run python tests/make_keys.py
"""

from __future__ import annotations

from pathlib import Path

from fourarm.operator.participant import VirtualParticipant
from fourarm.operator.population import ParticipantParams
from fourarm.params import load_params
from fourarm.play import devices as dv
from fourarm.play.session import FastClock, HumanFeet, KeyboardSource, run_session
from fourarm.sim.loop import ClosedLoop
from fourarm.sim.replay import Recording
from fourarm.task.monitor import detect_subtasks, geometry_from_params

OUT = Path(__file__).parent / "data" / "uf_grasp_lift.keys"
SECONDS = 20.0
KEY_OF = {(foot, dof, sign): key for key, (foot, dof, sign) in dv.KEYMAP.items()}


class Bot:
    """Keys held so that the keyboard's equilibrium follows the participant's."""

    def __init__(self, p):
        self.vp = VirtualParticipant(ParticipantParams(), p, 0)
        self.loop = None
        self.feet = None
        self.events: list[str] = []
        self.held: set = set()

    def keys(self, t_s: float) -> set:
        self.vp.act(self.loop.percept())
        diff = self.vp.xi_eq - self.feet.eq
        keys = set()
        for foot in range(2):
            for dof in range(5):
                step = dv.KEY_RATE[dof] * self.loop.dt
                if abs(diff[foot, dof]) > 0.5 * step:
                    keys.add(KEY_OF[(foot, dof, 1.0 if diff[foot, dof] > 0 else -1.0)])
        for k in sorted(keys - self.held):
            self.events.append(f"{t_s!r} {k} down")
        for k in sorted(self.held - keys):
            self.events.append(f"{t_s!r} {k} up")
        self.held = keys
        return keys


def main() -> None:
    p = load_params(strategy="U+F")
    bot = Bot(p)
    feet = HumanFeet(p, KeyboardSource(bot.keys))
    loop = ClosedLoop(p, feet, seed=0, max_time_s=SECONDS)
    bot.loop, bot.feet = loop, feet
    run_session(p, loop, FastClock(), Recording(loop))
    durations, falls = detect_subtasks(loop.log.as_dict(), geometry_from_params(p))
    print("sub-task times", durations, "falls", falls)
    header = ["# U+F, seed 0, the default participant through the keyboard (tests/make_keys.py)"]
    OUT.write_text("\n".join(header + bot.events) + "\n")
    print(f"wrote {OUT}: {len(bot.events)} events")


if __name__ == "__main__":
    main()
