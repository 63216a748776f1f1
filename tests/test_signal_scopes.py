"""Stop-signal scopes (``app.signals``) in this process: a stop signal is never lost (issue 24).

A signal that raises inside a finaliser (Python prints "Exception ignored" and goes on) must still
stop the command: the next scope acts on it. A signal that lands while an interrupt is already
being handled raises nothing more, so the command's one line and status 130 are written."""

from __future__ import annotations

import ast
import signal
import sys

import pytest

from robot_runtime.app.signals import SignalAbort, StopSignals


class _RaisesInFinaliser:
    """Sends the process a SIGTERM from its finaliser: the handler's abort is raised in there."""

    def __del__(self) -> None:
        signal.raise_signal(signal.SIGTERM)  # the handler runs before raise_signal returns


@pytest.fixture
def ignored(monkeypatch):
    """What Python reports as "Exception ignored" (the exceptions swallowed on the way)."""
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda unraisable: seen.append(unraisable.exc_value))
    return seen


def test_an_abort_swallowed_by_a_finaliser_stops_the_loop_entered_next(ignored):
    stops = []
    with StopSignals():
        _RaisesInFinaliser()  # dropped at once: its finaliser runs here, the abort is swallowed
        assert [type(e) for e in ignored] == [SignalAbort]
        with StopSignals(stops.append):  # the loop's scope: stops before its first step
            assert stops == ["SIGTERM"]
        with StopSignals(stops.append):  # acted on once, not again
            pass
    assert stops == ["SIGTERM"]


def test_an_abort_swallowed_before_a_command_ends_it_when_its_scope_is_entered(ignored):
    with StopSignals():
        _RaisesInFinaliser()
        with pytest.raises(SignalAbort, match="stop signal SIGTERM"):
            with StopSignals():
                pytest.fail("the command began although a stop signal had been sent")
        assert signal.getsignal(signal.SIGTERM).__self__.request_stop is None  # the outer one still in place


def test_an_abort_that_reached_its_handler_is_not_acted_on_again():
    stops = []
    with StopSignals():
        with pytest.raises(SignalAbort):
            with StopSignals():
                signal.raise_signal(signal.SIGTERM)
        with StopSignals(stops.append):
            pass
    assert stops == []


def test_a_signal_while_an_interrupt_is_handled_raises_nothing_more():
    with StopSignals() as scope:
        try:
            signal.raise_signal(signal.SIGTERM)
            pytest.fail("the first stop signal did not raise")
        except SignalAbort:
            signal.raise_signal(signal.SIGHUP)  # while the one line is being written: noted only
        assert scope.received == ["SIGTERM", "SIGHUP"]
        with pytest.raises(SignalAbort, match="second stop signal SIGINT"):
            signal.raise_signal(signal.SIGINT)  # after the handling: a signal raises again


def test_python_m_has_no_line_a_stop_signal_can_escape_from(repo_root):
    """``python -m robot_runtime``: from its first handler on, every line is inside the ``try`` that
    turns an interrupt into one line and 130 (a SIGTERM between two lines once ended it with -2)."""
    tree = ast.parse((repo_root / "robot_runtime" / "__main__.py").read_text())
    kinds = [type(node) for node in tree.body]
    guard = tree.body[kinds.index(ast.Try)]
    before = tree.body[: kinds.index(ast.Try)]
    # Before it only the docstring and modules every interpreter has loaded before its first line.
    assert all(
        isinstance(n, ast.Expr) or (isinstance(n, ast.Import) and {a.name for a in n.names} <= {"os", "sys"})
        for n in before
    ), ast.unparse(before)
    inside = ast.unparse(guard.body)
    assert "StopSignals().__enter__()" in inside.splitlines()[1], inside  # the handlers, first of all
    assert "status = main()" in inside, inside
    caught = {ast.unparse(h.type) for h in guard.handlers}
    assert any("KeyboardInterrupt" in c for c in caught), caught
    after = ast.unparse(tree.body[kinds.index(ast.Try) + 1 :])
    assert "main(" not in after and "import robot_runtime" not in after, after
