"""The mission state machine, declared as data on ``transitions``."""
