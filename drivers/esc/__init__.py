"""Wheel ESC backends on a CAN bus: DroneCAN and VESC, sharing one bus supervisor."""
