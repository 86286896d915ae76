"""How a trial drives the closed loop with its operator.

A virtual participant runs inside the compiled loop: :func:`run_participant` calls, tick
after tick, the participant's own tick (:func:`fourarm.operator.participant.participant_tick`)
and the loop's two halves (:func:`fourarm.sim.loop.next_tick`), so a whole chunk of a trial
runs without returning to Python. It is the same sequence of calls as the loop's default
driver makes through :meth:`VirtualParticipant.act` (tested equal), only without Python in
between. Any other operator uses the loop's default (its ``act`` once per tick).

This module sits above ``fourarm.sim`` and ``fourarm.operator``, which never import each
other.
"""

from __future__ import annotations

import numpy as np

from fourarm.jit import jit, jit_inline
from fourarm.operator.participant import ParticipantModel, VirtualParticipant, participant_tick
from fourarm.sim.loop import ClosedLoop, LoopState, next_tick


@jit_inline
def participant_act(ls: LoopState, vp: ParticipantModel, rng: np.random.Generator,
                    leg_rng: np.random.Generator) -> bool:
    """The participant's tick between the loop's two halves: its feet (``ls.foot``) and
    hands (``ls.hand``, ``ls.screws_done``) from the percept. Returns whether it is done."""
    st = vp.plan.m[0]  # the participant's memory record
    participant_tick(vp, ls.percept, rng, leg_rng, ls.foot)
    hands, hand = st.hand, ls.hand
    for r in range(6):
        hand[r] = hands[r]
    ls.screws_done[0] = st.screws_done
    return st.done


@jit
def run_participant(ls: LoopState, vp: ParticipantModel, limit: int,
                    twin_rng: np.random.Generator, rng: np.random.Generator,
                    leg_rng: np.random.Generator) -> int:
    """Up to ``limit`` ticks of the loop ``ls`` driven by the participant ``vp``; stops one
    tick after the participant is done. Returns the number of ticks run."""
    ran = 0
    while ran < limit:
        done = participant_act(ls, vp, rng, leg_rng)
        next_tick(ls, twin_rng)
        ran += 1
        if done:
            break
    return ran


def participant_driver(loop: ClosedLoop, max_ticks: int) -> int:
    """A :class:`ClosedLoop` driver for a :class:`VirtualParticipant` operator."""
    vp = loop.operator
    n = int(loop.compiled(run_participant, loop.state, vp.model, max_ticks, loop.twin.rng,
                          vp.rng, vp.leg_rng))
    loop.tick_count += n
    return n


def driver_for(operator):
    """The compiled driver for a virtual participant, else None (the loop's default)."""
    return participant_driver if isinstance(operator, VirtualParticipant) else None
