"""The suite's test kit: one copy of each helper the tests share.

- :mod:`.polling`: ``wait_until``, the one bounded wait for threads and processes.
- :mod:`.clock`: ``ManualClock``, time that only the test moves.
- :mod:`.devices`: fake ESC bus, flight controller, LiDAR, camera and perception source.
- :mod:`.gcs`: ``FakeFirmware``, the firmware behind a ground-station link; ``Peer``, a
  ground station on loopback; ``Signer`` and ``deliver``, signed datagrams handed to a link.
- :mod:`.grids`: ``perception()``, score grids from a few numbers.
- :mod:`.mission`: ``MissionRig``, a mission on a manual clock fed tick by tick.
- :mod:`.links`: a free loopback port; the FC driver's args for a simulated FC.
- :mod:`.esc_bench`: a real ESC driver against a simulated ESC node (imported on its
  own: it needs python-can and DroneCAN).
- :mod:`.systemd`: ``verify_units``, ``systemd-analyze verify`` on generated units
  (imported on its own).
- :mod:`.fault_mission` and :mod:`.fault_matrix`: a whole sim mission under one fault,
  watched from the bus, and the faults with their judge (imported on their own: they
  need PyBullet).
- :mod:`.crash`: ``rover-fw sim`` missions killed with SIGKILL, and the judge of their
  recordings and of the firmware started after them (imported on its own).

Tests import it as ``support`` (``tests/`` is on the path under pytest); the hand-run
scripts in ``tests/measure`` as ``tests.support``, hence the relative imports inside.
"""

from .clock import ManualClock
from .devices import FakeCamera, FakeEsc, FakeFc, FakeLidar, ScriptedPerception
from .grids import perception
from .polling import wait_until

__all__ = [
    "FakeCamera",
    "FakeEsc",
    "FakeFc",
    "FakeLidar",
    "ManualClock",
    "ScriptedPerception",
    "perception",
    "wait_until",
]
