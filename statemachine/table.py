"""The mission state machine as data: states, triggers, guards and callbacks by name.

Kept as plain dicts in the form ``transitions.Machine`` takes, so the running
machine (:mod:`statemachine.machine`) and the drawn diagram
(:mod:`statemachine.diagram`) are built from the very same table. Guards and
callbacks are names; :class:`statemachine.mission.Mission` supplies them.
"""

from __future__ import annotations

from typing import Any

IDLE = "idle"
LOOK_AROUND = "look_around"
NAVIGATE = "navigate"
TARGET_LOCK = "target_lock"
TRAPPED = "trapped"
HALTED = "halted"
MANUAL = "manual"
DONE = "done"
FAILED = "failed"

#: States in which the mission drives the wheels (and the limits and safety halts apply).
MOVING: tuple[str, ...] = (LOOK_AROUND, NAVIGATE, TARGET_LOCK, TRAPPED)
STATES: tuple[str, ...] = (IDLE, *MOVING, HALTED, MANUAL, DONE, FAILED)
#: Moving states that drive somewhere, so a supervisor halt there blocks them (trap, back-up).
DRIVING: tuple[str, ...] = (NAVIGATE, TARGET_LOCK)

#: What each state commands, for the docs table and the diagram tooltips.
COMMANDS: dict[str, str] = {
    IDLE: "zero velocity; waits for start()",
    LOOK_AROUND: "turn in place CCW at look_around.yaw_rate_rad_s until the FC heading turned 360",
    NAVIGATE: "turn to the chosen heading, then the motion mixer's (vx, vy, yaw rate)",
    TARGET_LOCK: "yaw toward the target's column, approach at approach_speed_fraction",
    TRAPPED: (
        "zero velocity for trap.settle_s, a back-up of trap.backup_distance_m when supervisor "
        "halts caused the trap, then the recovery look-around"
    ),
    HALTED: "zero velocity until the halt clears, then back to the state it interrupted",
    MANUAL: "the operator's newest command (zero once older than supervisor.command_timeout_s)",
    DONE: "zero velocity; the target was reached",
    FAILED: "zero velocity; a limit was exceeded or the mission could not continue",
}

Transition = dict[str, Any]

TRANSITIONS: tuple[Transition, ...] = (
    # start: the initial look-around, or straight ahead when look-around is ablated
    {
        "trigger": "start",
        "source": IDLE,
        "dest": LOOK_AROUND,
        "conditions": "look_around_enabled",
        "before": "begin_mission",
        "after": "begin_look_around",
    },
    {
        "trigger": "start",
        "source": IDLE,
        "dest": NAVIGATE,
        "unless": "look_around_enabled",
        "before": "begin_mission",
        "after": "begin_navigate",
    },
    {"trigger": "scan_done", "source": LOOK_AROUND, "dest": NAVIGATE, "after": "begin_navigate"},
    {
        "trigger": "spot",
        "source": [LOOK_AROUND, NAVIGATE],
        "dest": TARGET_LOCK,
        "after": "begin_target_lock",
    },
    {
        "trigger": "trap",
        "source": [NAVIGATE, TARGET_LOCK],
        "dest": TRAPPED,
        "after": "begin_trapped",
    },
    {
        "trigger": "trap",
        "source": HALTED,
        "dest": TRAPPED,
        "conditions": "halted_while_driving",
        "after": "begin_trapped",
    },
    {
        "trigger": "recover",
        "source": TRAPPED,
        "dest": LOOK_AROUND,
        "conditions": "look_around_enabled",
        "after": "begin_look_around",
    },
    {
        "trigger": "recover",
        "source": TRAPPED,
        "dest": FAILED,
        "unless": "look_around_enabled",
        "after": "finish_mission",
    },
    {"trigger": "lose", "source": TARGET_LOCK, "dest": NAVIGATE, "after": "begin_navigate"},
    {"trigger": "succeed", "source": TARGET_LOCK, "dest": DONE, "after": "finish_mission"},
    {"trigger": "fail", "source": [*MOVING, HALTED], "dest": FAILED, "after": "finish_mission"},
    {"trigger": "halt", "source": list(MOVING), "dest": HALTED, "before": "remember_halt"},
    # a second halt cause while halted latches it without leaving the state
    {"trigger": "halt", "source": HALTED, "dest": None, "before": "remember_halt"},
    *(
        {
            "trigger": "resume",
            "source": HALTED,
            "dest": state,
            "prepare": "release_halt",
            "conditions": ["returns_here", "halt_clear"],
            "after": "end_halt",
        }
        for state in MOVING
    ),
    {
        "trigger": "manual",
        "source": [s for s in STATES if s != MANUAL],
        "dest": MANUAL,
        "after": "begin_manual",
    },
    {"trigger": "release_manual", "source": MANUAL, "dest": IDLE, "after": "end_manual"},
    {"trigger": "reset", "source": [DONE, FAILED], "dest": IDLE},
)

TRIGGERS: tuple[str, ...] = tuple(dict.fromkeys(t["trigger"] for t in TRANSITIONS))


def callback_names() -> set[str]:
    """Every guard and callback name the table uses, so a model can be checked for all of them."""
    names: set[str] = set()
    for t in TRANSITIONS:
        for key in ("conditions", "unless", "before", "after", "prepare"):
            value = t.get(key)
            if value is None:
                continue
            names.update([value] if isinstance(value, str) else value)
    return names
