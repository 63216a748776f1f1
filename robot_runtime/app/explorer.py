"""The explorer: the chemotaxis controller as a loop policy, and ``run_explorer`` for ``robot-runtime run``.

``ExplorerPolicy`` feeds each fresh microphone level and the bumper to ``ChemotaxisController``
and returns its command; while the microphone is stale the loop stops the wheels and the policy
only reports the controller's state (nothing stale enters the block filter). ``run_explorer``
opens the base and the microphone, runs the loop for ``run.duration_s`` and returns the summary
(or raises ``RunFailed`` carrying the same complete summary when a device failed).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from robot_runtime.app.config import RuntimeConfig
from robot_runtime.app.loop import ControlLoop, Decision, Observation, Policy, RunFailed
from robot_runtime.app.observers import RunStats
from robot_runtime.app.records import Observers, RunObserver
from robot_runtime.app.robot import Robot, open_robot, opened, run_info
from robot_runtime.core.clock import Clock
from robot_runtime.model.controller import ACTION_NAMES, STOPPED, ChemotaxisController


class ExplorerPolicy(Policy):
    """One robot's chemotaxis; ``nest_position`` (a simulated world's truth) is only recorded."""

    uses_microphone = True

    def __init__(
        self, controller: ChemotaxisController, nest_position: Callable[[], tuple[float, float] | None] | None = None
    ) -> None:
        if controller.n != 1:
            raise ValueError("the control loop drives one robot; use the swarm simulator for batches")
        self.controller = controller
        self.nest_position = nest_position

    def _nest(self) -> tuple[float, float] | None:
        return self.nest_position() if self.nest_position is not None else None

    def update(self, observation: Observation) -> Decision:
        bumper = observation.state.bumper
        sample = observation.sample
        if sample is None:  # the loop calls on_stale instead
            raise ValueError("ExplorerPolicy.update needs a fresh sample")
        out = self.controller.update(np.array([sample.level]), np.array([bumper]))
        return Decision(
            speed_m_s=float(out.forward_speed[0]),
            turn_rate_rad_s=float(out.turn_rate[0]),
            action=ACTION_NAMES[int(out.action[0])],
            filtered=float(out.filtered[0]),
            gradient=int(out.gradient[0]),
            probability=float(out.probability[0]),
            new_turn=bool(out.new_turn[0]),
            nest_xy_m=self._nest(),
            events=("bumper: contact turn",) if bumper else (),
        )

    def on_stale(self, observation: Observation) -> Decision:
        c = self.controller
        return Decision(
            action=ACTION_NAMES[STOPPED],
            filtered=float(c.filtered[0]),
            gradient=int(c.gradient[0]),
            probability=float(c.probability[0]),
            nest_xy_m=self._nest(),
        )

    def summary(self) -> dict:
        return {"turns": int(self.controller.turns[0])}


def make_explorer_loop(cfg: RuntimeConfig, robot: Robot, observers: Sequence[RunObserver] = ()) -> ControlLoop:
    """The explorer's loop on an opened robot (base and microphone)."""
    controller = ChemotaxisController(cfg.controller_params(), 1, robot.context.rng("controller"))
    policy = ExplorerPolicy(controller, robot.nest_position if robot.knows_nest else None)
    return ControlLoop(
        policy,
        opened(robot.base, "base"),
        robot.clock,
        dt_s=cfg.control.dt_s,
        microphone=opened(robot.microphone, "microphone"),
        stale_sample_s=cfg.control.stale_sample_s,
        observers=observers,
        frame=robot.frame,
    )


def run_explorer(cfg: RuntimeConfig, observers: Sequence[RunObserver] = (), clock: Clock | None = None) -> dict:
    """Run one explorer for ``cfg.run.duration_s``; returns the summary (loop + statistics)."""
    stats = RunStats()
    with open_robot(cfg, ("base", "microphone"), clock) as robot:
        loop = make_explorer_loop(cfg, robot, [stats, *observers])

        def complete(summary: dict) -> dict:
            summary.update(stats.summary())
            base = opened(robot.base, "base")
            summary["microphone"] = opened(robot.microphone, "microphone").stats()
            summary["base"] = base.stats()
            summary["final_command"] = list(base.last_command)
            return summary

        try:
            return complete(loop.run(cfg.run.duration_s, run_info(cfg, "explorer", robot)))
        except RunFailed as failed:
            complete(failed.summary)  # a device failed: the summary still says what the run did
            raise
        finally:
            Observers(observers).close()
