"""Cyclone DDS on loopback by default: a domain whose network is one interface (``lo``
unless a lab network is named), ROS 2's topic names (``rt/<name>``), CDR on the wire (no
pickles)."""

from __future__ import annotations

from xml.sax.saxutils import escape, quoteattr

from fourarm.errors import ConfigError


def domain_config(interface: str = "lo", trace_file: str | None = None) -> str:
    """Cyclone DDS configuration limited to ``interface`` (the only interface it selects,
    sends from and joins multicast groups on). ``trace_file``: Cyclone's own log of the
    configuration in force (its selected interfaces and own address)."""
    if not interface or any(c.isspace() for c in interface):
        raise ConfigError(f"--interface {interface!r}: expected a network interface name")
    trace = ("" if trace_file is None else "<Tracing><Category>config</Category><OutputFile>"
             f"{escape(str(trace_file))}</OutputFile></Tracing>")
    return ("<CycloneDDS><Domain><General><Interfaces><NetworkInterface "
            f"name={quoteattr(interface)}/></Interfaces></General>{trace}</Domain></CycloneDDS>")


def check_interface(interface: str) -> None:
    """ConfigError unless ``interface`` is a network interface of this machine."""
    import socket

    domain_config(interface)  # the name's form
    names = [n for _, n in socket.if_nameindex()]
    if interface not in names:
        raise ConfigError(f"--interface {interface!r}: no such network interface here "
                          f"(there are: {', '.join(names)})")


def participant(domain_id: int = 0, interface: str = "lo", trace_file: str | None = None):
    """A DomainParticipant on ``domain_id`` (0-232) limited to ``interface``."""
    from cyclonedds.core import DDSException
    from cyclonedds.domain import Domain, DomainParticipant

    if not 0 <= int(domain_id) <= 232:
        raise ConfigError(f"--domain-id {domain_id}: expected 0-232 (DDS domain ids)")
    config = domain_config(interface, trace_file)
    check_interface(interface)
    try:
        domain = Domain(int(domain_id), config)
    except DDSException as exc:
        raise ConfigError(f"DDS domain {domain_id} on {interface}: Cyclone DDS refused it "
                          f"({exc})") from exc
    dp = DomainParticipant(int(domain_id))
    dp._fourarm_domain = domain  # keep the configured domain alive with its participant
    return dp


def ros_topic(name: str) -> str:
    """ROS 2's DDS name of topic ``name`` (``/fourarm/left/joint_states`` ->
    ``rt/fourarm/left/joint_states``)."""
    return "rt/" + name.lstrip("/")
