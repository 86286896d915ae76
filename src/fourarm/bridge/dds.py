"""Cyclone DDS on loopback by default: a domain whose network is one interface (``lo``
unless a lab network is named), ROS 2's topic names (``rt/<name>``), CDR on the wire (no
pickles)."""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from fourarm.errors import ConfigError


def domain_config(interface: str = "lo") -> str:
    """Cyclone DDS configuration limited to ``interface``."""
    if not interface or any(c.isspace() for c in interface):
        raise ConfigError(f"--interface {interface!r}: expected a network interface name")
    return ("<CycloneDDS><Domain><General><Interfaces><NetworkInterface "
            f"name={quoteattr(interface)}/></Interfaces></General></Domain></CycloneDDS>")


def participant(domain_id: int = 0, interface: str = "lo"):
    """A DomainParticipant on ``domain_id`` (0-232) limited to ``interface``."""
    from cyclonedds.domain import Domain, DomainParticipant

    if not 0 <= int(domain_id) <= 232:
        raise ConfigError(f"--domain-id {domain_id}: expected 0-232 (DDS domain ids)")
    domain = Domain(int(domain_id), domain_config(interface))
    dp = DomainParticipant(int(domain_id))
    dp._fourarm_domain = domain  # keep the configured domain alive with its participant
    return dp


def ros_topic(name: str) -> str:
    """ROS 2's DDS name of topic ``name`` (``/fourarm/left/joint_states`` ->
    ``rt/fourarm/left/joint_states``)."""
    return "rt/" + name.lstrip("/")
