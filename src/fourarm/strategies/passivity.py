"""The passivity layer (paper §5, future work; Franken et al. 2011, Ferraguti et al. 2015b):
four energy tanks under the strategies' commands, one per port: robot left, robot right
(``robot_side``, in the strategy's tick) and platform left, platform right (``platform_side``,
where the platforms are: the loop applies it to the torque a platform receives).

Each tick a port's power is what its controller delivers through it, P = F_R,c . v + T_R,c .
omega for a robot (the palm's measured twist), P = tau_M,c . xi_dot for a platform. A tank
pays P dt when P > 0 and harvests -P dt when P < 0 (damping returns energy, and so does a
person pushing against the rendering). When it cannot pay without falling below the minimum,
the port's command is scaled by alpha = (E - E_min) / (P dt) in [0, 1]. Energy above the
maximum is dissipated (not stored). Each tank sends a share of its energy above
``share_level_j`` to its partner on the other side (robot i <-> platform i) with the messages
of the (delayed) channel, so energy put in by the person at the platforms can be spent by the
robots (and, if ``share_to_platforms_per_s`` > 0, the other way round); the two tanks of
one side also even out their levels (``pool_rate_per_s``, no delay: they are on the same
machine).

A model: the power of the coming period is estimated from this tick's measured velocity (the
command is held for one period while the velocity changes); the passivity check of the tests
uses the same estimate recomputed from the log.
"""

from __future__ import annotations

from fourarm.jit import jit
from fourarm.strategies.state import Sensed, StrategyConstants, StrategyState, TickOutput


@jit
def port_scale(level_j: float, power_w: float, dt_s: float, min_j: float) -> float:
    """alpha in [0, 1]: the share of a command with power ``power_w`` (W) its tank can pay
    for one period ``dt_s`` without falling below ``min_j`` (1 when the port absorbs
    energy or the tank can pay it all)."""
    demand = power_w * dt_s
    if demand <= 0.0 or level_j - demand >= min_j:
        return 1.0
    return max(level_j - min_j, 0.0) / demand


@jit
def tank_after(level_j: float, power_w: float, dt_s: float, max_j: float) -> float:
    """The level after the port exchanged ``power_w`` (already scaled) for one period,
    capped at ``max_j`` (the excess is dissipated)."""
    return min(level_j - power_w * dt_s, max_j)


@jit
def share(level_j: float, rate_per_s: float, k: StrategyConstants, dt_s: float) -> float:
    """The energy a tank sends its partner this tick (J): ``rate_per_s`` of what it holds
    above ``share_level_j``."""
    return rate_per_s * dt_s * max(level_j - k.share_level_j, 0.0)


@jit
def pool(levels, k: StrategyConstants, dt_s: float) -> None:
    """The two tanks of one side even out their levels (``pool_rate_per_s``): energy moves,
    none is made or lost."""
    flow = k.pool_rate_per_s * dt_s * 0.5 * (levels[1] - levels[0])
    levels[0] += flow
    levels[1] -= flow


@jit
def robot_side(k: StrategyConstants, s: StrategyState, x: Sensed, dt_s: float,
               out: TickOutput) -> None:
    """The robots' tanks: receive the platforms' energy (``x.energy_in_j``), scale each arm's
    wrench to what its tank can pay, update the tank, send the share (``out.energy_out_j``).
    Writes ``out.tank_scale`` and ``out.port_power_w``."""
    force, torque = out.force_control_n, out.torque_control_nm
    vel, angvel = x.palm_velocity_m_s, x.palm_angvel_rad_s
    for i in range(2):
        level = min(s.tank_j[i] + x.energy_in_j[i], k.tank_max_j)
        power = 0.0
        for r in range(3):
            power += force[i, r] * vel[i, r] + torque[i, r] * angvel[i, r]
        alpha = port_scale(level, power, dt_s, k.tank_min_j)
        if alpha < 1.0:
            for r in range(3):
                force[i, r] *= alpha
                torque[i, r] *= alpha
        level = tank_after(level, alpha * power, dt_s, k.tank_max_j)
        sent = share(level, k.share_to_platforms_per_s, k, dt_s)
        s.tank_j[i] = level - sent
        out.energy_out_j[i] = sent
        out.tank_scale[i] = alpha
        out.port_power_w[i] = alpha * power
    pool(s.tank_j, k, dt_s)


@jit
def platform_side(k: StrategyConstants, levels, energy_in, xi_dot, tau, dt_s: float,
                  scale_out, power_out, energy_out) -> None:
    """The platforms' tanks ``levels`` (2,): receive ``energy_in`` (2,) from the robots,
    scale each platform's torque ``tau`` (2, 5, in place) to what its tank can pay at the
    platform's speed ``xi_dot`` (2, 5), update, and put the share to send back in
    ``energy_out`` (2,). Writes ``scale_out`` and ``power_out`` (2,)."""
    for i in range(2):
        level = min(levels[i] + energy_in[i], k.tank_max_j)
        power = 0.0
        for r in range(5):
            power += tau[i, r] * xi_dot[i, r]
        alpha = port_scale(level, power, dt_s, k.tank_min_j)
        if alpha < 1.0:
            for r in range(5):
                tau[i, r] *= alpha
        level = tank_after(level, alpha * power, dt_s, k.tank_max_j)
        sent = share(level, k.share_to_robots_per_s, k, dt_s)
        levels[i] = level - sent
        energy_out[i] = sent
        scale_out[i] = alpha
        power_out[i] = alpha * power
    pool(levels, k, dt_s)
