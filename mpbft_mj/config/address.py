"""``HOST:PORT``: the one parser every address a user gives goes through (``--sil``,
``controller.sil_address``, ``--flightgear``, ``--connect``).

Part of :mod:`mpbft_mj.config`.
"""

from __future__ import annotations

from ..errors import ConfigError

#: the highest UDP/TCP port
MAX_PORT = 65535


def parse_host_port(text: str, *, what: str, example: str, default_port: int | None = None,
                    lowest_port: int = 1) -> tuple[str, int]:
    """``HOST:PORT`` (or ``[IPv6]:PORT``; ``HOST`` alone where ``default_port`` is given, an
    unbracketed IPv6 address too) -> ``(host, port)``, without resolving the host.

    Args:
        text: what the user gave.
        what: how the user gave it, named in the message (``"--sil"``).
        example: a valid address, shown in the message.
        default_port: the port when ``text`` names none (None: a port is required).
        lowest_port: the lowest valid port (0 where the system may choose one).

    Raises:
        ConfigError: one line naming ``text`` and what is valid.
    """
    text = str(text)
    port_text: str | None
    if text.startswith("["):  # [IPv6]:PORT
        host, _, rest = text[1:].partition("]")
        port_text = rest[1:] if rest.startswith(":") else None
    elif default_port is not None and text.count(":") != 1:  # a bare host name or IPv6 address
        host, port_text = text, None
    else:
        host, sep, port_text = text.rpartition(":")
        if not sep:
            host, port_text = text, None
    valid = f"expected HOST:PORT, e.g. {example} (port {lowest_port}-{MAX_PORT})"
    if port_text is None:
        if default_port is None:
            raise ConfigError(f"{what} {text!r}: {valid}")
        port_text = str(default_port)
    if not host:
        raise ConfigError(f"{what} {text!r}: {valid}")
    if not (port_text.isascii() and port_text.isdigit()):
        raise ConfigError(f"{what} {text!r}: port {port_text!r} is not a number; {valid}")
    port = int(port_text)
    if not lowest_port <= port <= MAX_PORT:
        raise ConfigError(f"{what} {text!r}: port {port} is outside {lowest_port}-{MAX_PORT}; {valid}")
    return host, port
