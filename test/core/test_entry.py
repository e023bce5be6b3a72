"""How console programs end: signals deferred over a block, then taken as an interruption."""

import os
import signal

import pytest

from p2r_ros.core.entry import Interrupted, signals_deferred


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_within_a_deferred_block_interrupts_once_the_block_is_done(signum):
    before = signal.getsignal(signum)
    done = []
    with pytest.raises(Interrupted) as interruption:
        with signals_deferred():
            os.kill(os.getpid(), signum)
            os.kill(os.getpid(), signal.SIGTERM)  # a second one changes nothing
            done.append('the rest of the block ran')
    assert done == ['the rest of the block ran'] and interruption.value.signum == signum
    assert signal.getsignal(signum) is before  # the handlers before the block are back


def test_a_deferred_block_without_a_signal_ends_as_it_would():
    with signals_deferred():
        result = 2 + 2
    assert result == 4
    with pytest.raises(ValueError, match='its own error'):
        with signals_deferred():
            raise ValueError('its own error')
