"""Shared fixtures. Tolerances are explained where they are used."""

from __future__ import annotations

import dataclasses
import socket

import mujoco
import pytest

from mpbft_mj.config import Scenario


def scenario_with(base: Scenario | None = None, **sections) -> Scenario:
    """A copy of ``base`` (default scenario) with fields of sections replaced:
    ``scenario_with(sim={"linearized": True}, controller={"kp": 20.0})``."""
    s = base or Scenario()
    changes = {}
    attr = {"simulation": "sim", "requirements": "thresholds"}
    for name, fields in sections.items():
        name = attr.get(name, name)
        changes[name] = dataclasses.replace(getattr(s, name), **fields)
    return s.replace(**changes)


def udp_receiver(timeout_s: float = 0.3):
    """A UDP socket on a free loopback port, and the port (a stand-in FlightGear)."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(timeout_s)
    return rx, rx.getsockname()[1]


def drain_packets(rx) -> list[dict]:
    """Every FlightGear packet queued on ``rx``, decoded; closes it."""
    from mpbft_mj.sinks.flightgear import decode

    got = []
    while True:
        try:
            got.append(decode(rx.recv(1024)))
        except socket.timeout:
            break
    rx.close()
    return got


@pytest.fixture(autouse=True)
def _no_leftover_callbacks():
    """Every test starts and must end with MuJoCo's global callbacks removed."""
    assert mujoco.get_mjcb_control() is None and mujoco.get_mjcb_passive() is None
    yield
    assert mujoco.get_mjcb_control() is None, "a test left mjcb_control installed"
    assert mujoco.get_mjcb_passive() is None, "a test left mjcb_passive installed"


def pytest_addoption(parser):
    parser.addoption("--flightgear", action="store_true", default=False,
                     help="run the tests that start a real FlightGear (make test-flightgear)")
    parser.addoption("--realtime", action="store_true", default=False,
                     help="run the tests that assert wall-clock figures (make test-realtime; needs an idle machine)")


def pytest_collection_modifyitems(config, items):
    skips = {
        "flightgear": (config.getoption("--flightgear"), "needs a real FlightGear: run `make test-flightgear` "
                                                         "(apt-get install flightgear xvfb dbus)"),
        "realtime": (config.getoption("--realtime"), "asserts wall-clock timing: run `make test-realtime` on an "
                                                     "idle machine (or see `mpbft bench`)"),
    }
    for item in items:
        for marker, (wanted, reason) in skips.items():
            if marker in item.keywords and not wanted:
                item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture(scope="session", autouse=True)
def _nothing_written_into_the_checkout():
    """No test may leave files in the repository's top folder (outputs belong in tmp_path): a
    fuzzed relative path once did."""
    import pathlib

    root = pathlib.Path(__file__).resolve().parent.parent
    allowed = {".venv", ".git", ".pytest_cache", ".hypothesis", ".ruff_cache", "build", "MUJOCO_LOG.TXT"}
    before = {p.name for p in root.iterdir()}
    yield
    new = [n for n in sorted({p.name for p in root.iterdir()} - before - allowed) if not n.endswith(".egg-info")]
    assert not new, f"tests wrote into the checkout: {new}"
