"""Ctrl-C and SIGTERM that a C extension swallowed are still reported as interruptions."""

import signal

import mujoco
import pytest

from regen_mj import interrupts


class _SignalInConversion:
    """A number whose conversion is where the signal lands (as SIGTERM did in CI, inside the
    conversion of an ``MjsHField.size`` list)."""

    def __init__(self, signum: int):
        self.signum = signum

    def __float__(self) -> float:
        interrupts._on_signal(self.signum, None)
        return 0.0  # pragma: no cover - the handler raises


@pytest.mark.parametrize("signum, kind", [(signal.SIGTERM, interrupts.Terminated),
                                          (signal.SIGINT, KeyboardInterrupt)])
def test_interrupt_swallowed_by_mujoco_bindings_is_recognised(signum, kind):
    """Catches a SIGTERM during an MjSpec setter reported as a TypeError traceback (exit 1): the
    bindings replace the handler's exception by "incompatible function arguments"."""
    hfield = mujoco.MjSpec().add_hfield()
    with interrupts.handled():
        with pytest.raises(TypeError) as caught:
            hfield.size = [1.0, 1.0, _SignalInConversion(signum), 1.0]
        interrupt = interrupts.interruption(caught.value)
        assert type(interrupt) is kind and interrupts.signum_of(interrupt) == signum
    assert interrupts.interruption(TypeError("after the block")) is None  # nothing is left over


def test_an_error_without_a_signal_is_not_an_interruption():
    with interrupts.handled():
        assert interrupts.interruption(TypeError("a real bug")) is None
        chained = ValueError("during the interruption")
        chained.__context__ = KeyboardInterrupt()
        assert isinstance(interrupts.interruption(chained), KeyboardInterrupt)


def test_handled_restores_the_previous_handlers():
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with interrupts.handled():
        assert signal.getsignal(signal.SIGTERM) is interrupts._on_signal
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before


def test_an_interruption_held_while_workers_start_still_joins_them(monkeypatch):
    """Catches the native batch's workers left stepping MuJoCo when the interruption held during
    `Thread.start` (`interrupts.blocked`) is delivered as the block ends: it must raise inside the
    try that joins the workers (raised outside it, the exiting interpreter crashed under a worker
    still in mj_step: SIGSEGV after "regen-mj: terminated", seen in CI's sweep kill test)."""
    import contextlib
    import threading

    from regen_mj import native
    from regen_mj.controllers import PassiveDamper
    from regen_mj.rollout import RunConfig

    @contextlib.contextmanager
    def delivered_on_exit():
        yield
        raise interrupts.Terminated()  # what the pending SIGTERM does when the mask is restored

    monkeypatch.setattr(native, "blocked", delivered_on_exit)
    with pytest.raises(interrupts.Terminated):
        native.run_batch(PassiveDamper(1500.0), RunConfig(duration=20.0), seeds=[0, 1, 2, 3], nthread=2,
                         plugin_sums=True)
    assert not [t for t in threading.enumerate() if t.name.startswith("regen_mj-native-")]
