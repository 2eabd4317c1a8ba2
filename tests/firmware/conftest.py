"""The firmware tests' peer: grbl-sim, built once per run from ``../shared/peers`` (or
``$SAGABOT_PEERS``) into the build script's cache. Where the peers are absent (a user's plain
clone) the firmware's half of each scenario is skipped, saying why; with
``SAGABOT_FIRMWARE=required`` (CI's .ci/run) that is a failure instead, so CI always runs them."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sagabot.hal.emulator.firmware import PEERS_ENV, FirmwareError, build, peers_folder

#: The environment variable that makes a missing peer a failure, and its value.
REQUIRED_ENV, REQUIRED = "SAGABOT_FIRMWARE", "required"


def _unavailable(why: str) -> None:
    if os.environ.get(REQUIRED_ENV) == REQUIRED:
        pytest.fail(f"{why} ({REQUIRED_ENV}={REQUIRED}: the firmware tests must run)")
    pytest.skip(why)


@pytest.fixture(scope="session")
def grbl_sim():
    """The path of grbl-sim's program, built once per run (about 15 s the first time)."""
    peers = peers_folder(Path(__file__).resolve().parents[2])
    if peers is None:
        _unavailable(
            f"GRBL 1.1h (grbl-sim) is not at hand: no ../shared/peers beside this checkout and "
            f"no ${PEERS_ENV}"
        )
    try:
        return build(peers)
    except FirmwareError as error:
        _unavailable(f"grbl-sim could not be built: {error}")


@pytest.fixture(params=["emulator", "firmware"])
def device(request):
    """Which device a scenario runs on: our emulator, and GRBL 1.1h itself; the firmware's
    program (None for the emulator)."""
    if request.param == "firmware":
        return request.param, request.getfixturevalue("grbl_sim")
    return request.param, None
