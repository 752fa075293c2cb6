"""PX4's flight modes as they appear on MAVLink (HEARTBEAT.custom_mode, DO_SET_MODE).

custom_mode = main << 16 | sub << 24 (PX4 ``px4_custom_mode.h``); DO_SET_MODE
carries base_mode in param1 (CUSTOM_MODE_ENABLED), main in param2, sub in param3.
"""

from __future__ import annotations

from enum import Enum


class Px4Mode(Enum):
    """(main, sub) pairs; the names are PX4's."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    AUTO_READY = (4, 1)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)  # "Hold"; Offboard.stop() asks for it
    AUTO_MISSION = (4, 4)
    AUTO_RTL = (4, 5)
    AUTO_LAND = (4, 6)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def main(self) -> int:
        return self.value[0]

    @property
    def sub(self) -> int:
        return self.value[1]

    @property
    def custom_mode(self) -> int:
        return (self.main << 16) | (self.sub << 24)

    @staticmethod
    def from_custom_mode(custom_mode: int) -> "Px4Mode | None":
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        return Px4Mode.from_main_sub(main, sub)

    @staticmethod
    def from_main_sub(main: int, sub: int) -> "Px4Mode | None":
        """The mode DO_SET_MODE asks for; sub is ignored outside AUTO (PX4 does the same)."""
        for mode in Px4Mode:
            if mode.main == main and (main != 4 or mode.sub == sub):
                return mode
        return None
