"""Stage commands between their arrival and the step boundary that applies them: latest wins per topic.

Pure Python (no ROS). The node's physics thread takes every command that has arrived on the command
topics at the start of each step and ``offer``s it here; ``take`` then returns what that step boundary
applies. The semantics:

- every command is validated and counted the moment it is offered: ``received`` = ``applied`` +
  ``superseded`` + ``rejected`` (+ the at most one per topic waiting for ``take``);
- a refused command (NaN, inf, beyond a limit) changes nothing: the topic keeps its previous set-point
  (or the newer valid one that arrived before it in the same step);
- a command is a set-point, a state rather than an event: of the valid commands of one topic offered
  between two steps only the newest is applied, the older ones are ``superseded`` (no step ran while
  they were the target, so applying them would change nothing the model sees);
- the newest commands of different topics are applied in the order they arrived, since ``depth`` and
  ``normal_force`` both drive the depth axis and the later one sets its mode;
- a topic with several components (``twist``, ``load``: ``TOPIC_KINDS``) is one command: all its components
  are admissible or the whole message is refused, and they are applied together, in component order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from fingertip_sim.sim.stage import COMMAND_KINDS, LOAD_KINDS, VELOCITY_KINDS, CommandError

# The command topics ``~/cmd/<topic>`` and the stage command kinds each message sets, in order. The scalar
# topics (std_msgs/Float64) are named after their kind; ``twist`` is geometry_msgs/Twist (linear.x, linear.y
# [m/s], angular.z [rad/s]) and ``load`` geometry_msgs/Wrench (force.x, force.y [N], torque.z [N m]).
TOPIC_KINDS: dict[str, tuple[str, ...]] = {
    "depth": ("depth",),
    "normal_force": ("normal_force",),
    "velocity": ("velocity",),
    "orientation": ("orientation",),
    "twist": VELOCITY_KINDS,
    "load": LOAD_KINDS,
}


@dataclass(frozen=True)
class PendingCommand:
    """A validated set-point waiting for the next step boundary, with its wall-clock times [ns]."""

    kind: str  # the topic, for a topic of several components (``parts``)
    value: float
    arrival_wall_ns: int  # when the middleware received it
    publish_wall_ns: int  # when its publisher sent it (= arrival if unknown)
    order: int  # offer order, across topics
    parts: tuple[tuple[str, float], ...] = ()  # (kind, value) of each component of a several-component topic

    @property
    def commands(self) -> tuple[tuple[str, float], ...]:
        """The stage commands to apply, in order: (kind, value) pairs."""
        return self.parts or ((self.kind, self.value),)


class CommandIntake:
    """Latest-wins slots for the stage command topics, with counters; see the module docstring.

    ``check(kind, value)`` returns the admissible value or raises CommandError (``Stage.check``).
    Not thread-safe: one thread offers and takes.
    """

    def __init__(self, check: Callable[[str, float], float]) -> None:
        self._check = check
        self._slots: dict[str, PendingCommand] = {}
        self._order = 0
        self.received = 0
        self.applied = 0
        self.superseded = 0
        self.rejected = 0
        self.last_rejection = ""

    def offer(self, kind: str, value: float, arrival_wall_ns: int, publish_wall_ns: int) -> CommandError | None:
        """Count and validate one command; the error if it is refused (already counted), else None."""
        self.received += 1
        if kind not in COMMAND_KINDS:
            err = CommandError(f"unknown command {kind!r}")
        else:
            try:
                checked = self._check(kind, value)
            except CommandError as e:
                err = e
            else:
                if kind in self._slots:
                    self.superseded += 1
                self._order += 1
                self._slots[kind] = PendingCommand(kind, checked, arrival_wall_ns, publish_wall_ns, self._order)
                return None
        self.rejected += 1
        self.last_rejection = str(err)
        return err

    def offer_parts(
        self, topic: str, values: tuple[float, ...], arrival_wall_ns: int, publish_wall_ns: int
    ) -> CommandError | None:
        """Count and validate one message of a several-component ``topic`` (``TOPIC_KINDS``): all or nothing."""
        kinds = TOPIC_KINDS[topic]
        self.received += 1
        try:
            parts = tuple((k, self._check(k, v)) for k, v in zip(kinds, values, strict=True))
        except CommandError as err:
            self.rejected += 1
            self.last_rejection = str(err)
            return err
        if topic in self._slots:
            self.superseded += 1
        self._order += 1
        self._slots[topic] = PendingCommand(topic, 0.0, arrival_wall_ns, publish_wall_ns, self._order, parts)
        return None

    def take(self) -> list[PendingCommand]:
        """The newest valid command of each topic since the last take, in arrival order; counted as applied."""
        if not self._slots:
            return []
        # by arrival time: the node offers topic by topic, so offer order alone would rank topics, not arrivals
        due = sorted(self._slots.values(), key=lambda c: (c.arrival_wall_ns, c.order))
        self._slots.clear()
        self.applied += len(due)
        return due

    def reject_applied(self, error: CommandError) -> None:
        """A taken command that the stage refused after all (its limits changed in between): move its count."""
        self.applied -= 1
        self.rejected += 1
        self.last_rejection = str(error)
