"""The network between the feet and the robots, and the platform side of the passivity layer
(issue 16), as compiled stages of the loop's control half.

Up: each tick the platforms' reading (xi, xi_dot, its time stamp) and the energy the
platforms' tanks send leave as one message, delivered ``platform_to_robot_s`` later (plus a
uniform jitter, in order; lost with ``loss_probability``: the strategy keeps the last message
it got). Down: the strategy's platform torques and the robots' tank energy, delivered
``robot_to_platform_s`` later the same way; a platform applies the last torque it received.
The feet feel their own platforms at once (the operator's percept and the firmware's walls use
the platform's own state), and the log records what the platforms did.

With no delay, jitter or loss (``NetState.enabled`` False) nothing is queued: the messages pass
within the tick, and a trial is bit for bit the one without this module.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fourarm.jit import jit
from fourarm.params.model import Params


class NetState(NamedTuple):
    """Both directions' queues (rings of messages with their delivery tick), what was last
    delivered, the platforms' own state and the platforms' tanks."""

    enabled: bool
    up_ticks: int  # delay of the platform messages (ticks)
    down_ticks: int
    jitter_ticks: int
    loss: float
    tick: np.ndarray  # (1,) int64: ticks so far
    # up: platform -> strategy
    up_xi: np.ndarray  # (C, 2, 5)
    up_xi_dot: np.ndarray  # (C, 2, 5)
    up_stamp: np.ndarray  # (C, 2) each platform's sample time
    up_energy: np.ndarray  # (C, 2)
    up_due: np.ndarray  # (C,) int64 delivery tick
    up_ring: np.ndarray  # (3,) int64: head, count, last due
    # down: strategy -> platform
    down_tau: np.ndarray  # (C, 2, 5)
    down_energy: np.ndarray  # (C, 2)
    down_due: np.ndarray  # (C,) int64
    down_ring: np.ndarray  # (3,) int64
    # delivered
    got_xi: np.ndarray  # (2, 5) the last platform state the strategy got
    got_xi_dot: np.ndarray  # (2, 5)
    got_stamp: np.ndarray  # (2,)
    got_tau: np.ndarray  # (2, 5) the torque the platforms apply
    # the platforms' own state this tick and their tanks
    xi: np.ndarray  # (2, 5)
    xi_dot: np.ndarray  # (2, 5)
    tank_j: np.ndarray  # (2,) platform tanks
    tank_scale: np.ndarray  # (2,)
    port_power_w: np.ndarray  # (2,)
    energy_up: np.ndarray  # (2,) energy the platform tanks send this tick
    energy_down: np.ndarray  # (2,) energy the platform tanks receive this tick


def net_state(p: Params) -> NetState:
    """The network of ``p.delay`` and the platforms' tanks at ``p.passivity`` levels."""
    d, dt = p.delay, p.timing.control_dt_s
    up = int(round(d.platform_to_robot_s / dt))
    down = int(round(d.robot_to_platform_s / dt))
    jitter = int(round(d.jitter_s / dt))
    enabled = up > 0 or down > 0 or jitter > 0 or d.loss_probability > 0
    cap = (max(up, down) + jitter + 2) if enabled else 1
    z = np.zeros
    e0 = float(p.passivity.platform_initial_energy_j)
    return NetState(
        enabled=enabled, up_ticks=up, down_ticks=down, jitter_ticks=jitter,
        loss=float(d.loss_probability), tick=z(1, dtype=np.int64),
        up_xi=z((cap, 2, 5)), up_xi_dot=z((cap, 2, 5)), up_stamp=z((cap, 2)), up_energy=z((cap, 2)),
        up_due=z(cap, dtype=np.int64), up_ring=z(3, dtype=np.int64),
        down_tau=z((cap, 2, 5)), down_energy=z((cap, 2)), down_due=z(cap, dtype=np.int64),
        down_ring=z(3, dtype=np.int64),
        got_xi=z((2, 5)), got_xi_dot=z((2, 5)), got_stamp=np.full(2, -np.inf),
        got_tau=z((2, 5)), xi=z((2, 5)), xi_dot=z((2, 5)), tank_j=np.full(2, e0),
        tank_scale=np.ones(2), port_power_w=z(2), energy_up=z(2), energy_down=z(2))


@jit
def _due(net: NetState, ring: np.ndarray, delay: int, rng: np.random.Generator) -> int:
    """Delivery tick of a message sent now: after ``delay`` (+ jitter), never before the one
    sent before it (in order)."""
    due = net.tick[0] + delay
    if net.jitter_ticks > 0:
        due += int(rng.integers(0, net.jitter_ticks + 1))
    return max(due, ring[2])


@jit
def _lost(net: NetState, rng: np.random.Generator) -> bool:
    return net.loss > 0.0 and rng.random() < net.loss


@jit
def _book(net: NetState, ring: np.ndarray, due: np.ndarray, delay: int,
          rng: np.random.Generator) -> int:
    """The ring slot of a message sent now, its delivery tick booked in ``due``; -1 when the
    message is lost."""
    if _lost(net, rng):
        return -1
    j = (ring[0] + ring[1]) % due.shape[0]
    when = _due(net, ring, delay, rng)
    due[j] = when
    ring[2] = when
    ring[1] += 1
    return j


@jit
def _pop_due(net: NetState, ring: np.ndarray, due: np.ndarray) -> int:
    """The oldest queued message's slot, taken off the queue, if it is due now; else -1."""
    if ring[1] == 0 or due[ring[0]] > net.tick[0]:
        return -1
    j = ring[0]
    ring[0] = (j + 1) % due.shape[0]
    ring[1] -= 1
    return j


@jit
def send_up(net: NetState, stamps: np.ndarray, rng: np.random.Generator) -> None:
    """Queue this tick's platform message (the platforms' own state, the energy their tanks
    send)."""
    j = _book(net, net.up_ring, net.up_due, net.up_ticks, rng)
    if j < 0:
        return
    for i in range(2):
        for r in range(5):
            net.up_xi[j, i, r] = net.xi[i, r]
            net.up_xi_dot[j, i, r] = net.xi_dot[i, r]
        net.up_energy[j, i] = net.energy_up[i]
        net.up_stamp[j, i] = stamps[i]


@jit
def deliver_up(net: NetState, xi: np.ndarray, xi_dot: np.ndarray, stamps: np.ndarray,
               energy_in: np.ndarray) -> None:
    """Every queued platform message due by now: the last one's state into ``xi``,
    ``xi_dot`` and its time stamps into ``stamps`` (2,; -inf before the first); the energy
    of all of them into ``energy_in`` (2,)."""
    energy_in[0] = 0.0
    energy_in[1] = 0.0
    j = _pop_due(net, net.up_ring, net.up_due)
    while j >= 0:
        for i in range(2):
            for r in range(5):
                net.got_xi[i, r] = net.up_xi[j, i, r]
                net.got_xi_dot[i, r] = net.up_xi_dot[j, i, r]
            energy_in[i] += net.up_energy[j, i]
            net.got_stamp[i] = net.up_stamp[j, i]
        j = _pop_due(net, net.up_ring, net.up_due)
    for i in range(2):
        for r in range(5):
            xi[i, r] = net.got_xi[i, r]
            xi_dot[i, r] = net.got_xi_dot[i, r]
        stamps[i] = net.got_stamp[i]


@jit
def send_down(net: NetState, tau: np.ndarray, energy: np.ndarray,
              rng: np.random.Generator) -> None:
    """Queue the strategy's platform torques and the robots' tank energy."""
    j = _book(net, net.down_ring, net.down_due, net.down_ticks, rng)
    if j < 0:
        return
    for i in range(2):
        for r in range(5):
            net.down_tau[j, i, r] = tau[i, r]
        net.down_energy[j, i] = energy[i]


@jit
def deliver_down(net: NetState) -> None:
    """Every queued command due by now: the last one's torques into ``got_tau``, the energy
    of all of them into ``energy_down``."""
    net.energy_down[0] = 0.0
    net.energy_down[1] = 0.0
    j = _pop_due(net, net.down_ring, net.down_due)
    while j >= 0:
        for i in range(2):
            for r in range(5):
                net.got_tau[i, r] = net.down_tau[j, i, r]
            net.energy_down[i] += net.down_energy[j, i]
        j = _pop_due(net, net.down_ring, net.down_due)

def prefill(net: NetState, xi: np.ndarray, xi_dot: np.ndarray, dt_s: float) -> None:
    """The link ran before the trial began: the up queue holds the platforms' messages of
    the last ``up_ticks`` ticks (at rest at ``xi``, stamped at their times), the down queue
    idle commands (no torque), so the first ones arrive at tick 0."""
    if not net.enabled:
        return
    for ring, n, arrays in ((net.up_ring, net.up_ticks, "up"),
                            (net.down_ring, net.down_ticks, "down")):
        for j in range(n):
            sent = j - n  # tick of sending (negative: before the trial)
            if arrays == "up":
                net.up_xi[j], net.up_xi_dot[j] = xi, xi_dot
                net.up_stamp[j] = sent * dt_s
                net.up_due[j] = sent + n
            else:
                net.down_due[j] = sent + n
            ring[1] += 1
            ring[2] = sent + n
