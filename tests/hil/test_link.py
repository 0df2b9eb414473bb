"""Link behaviour that needs no firmware-specific setup: failures are one clear line."""

from __future__ import annotations

import pytest

from hil.link import Link, LinkError
from hil.rig import Rig

pytestmark = pytest.mark.hil


def test_a_port_that_does_not_exist_is_a_one_line_link_error():
    with pytest.raises(LinkError, match="cannot open /dev/ttyNOPE9") as err:
        Link("/dev/ttyNOPE9")
    assert "\n" not in str(err.value)


def test_a_board_that_vanishes_in_mid_session_is_a_one_line_link_error(firmware_image):
    rig = Rig("sim")
    board = rig.connect()
    try:
        board.arm([0] * 6, 45.0)
        rig.close()  # the simulated Uno goes away, as an unplugged USB cable would
        with pytest.raises(LinkError, match="went away|no STATUS|acknowledged nothing") as err:
            board.status()
        assert "\n" not in str(err.value)
    finally:
        board.close()
