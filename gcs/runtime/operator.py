"""Operator commands (Ctrl-C, MQTT ``abort``/``land``/``hold``/``resume``) reaching the loop."""

from __future__ import annotations

from dataclasses import dataclass, field

OPERATOR_COMMANDS = ("abort", "land", "hold", "resume")


@dataclass
class OperatorChannel:
    """Flags the control loop reads every tick; ``request`` is safe from any task on the loop."""

    stop_reason: str | None = None  # set by abort/land: the mission ends with a landing
    holding: bool = False
    log: list[tuple[str, dict]] = field(default_factory=list)

    def request(self, kind: str, payload: dict | None = None) -> None:
        if kind not in OPERATOR_COMMANDS:
            raise ValueError(f"unknown operator command {kind!r} (known: {', '.join(OPERATOR_COMMANDS)})")
        self.log.append((kind, dict(payload or {})))
        if kind in ("abort", "land"):
            if self.stop_reason is None:
                self.stop_reason = f"operator {kind}"
        elif kind == "hold":
            self.holding = True
        elif kind == "resume":
            self.holding = False

    # callable as an MQTT bridge's on_command(kind, payload)
    def __call__(self, kind: str, payload: dict | None = None) -> None:
        self.request(kind, payload)
