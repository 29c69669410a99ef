"""In-process simulated devices for lockstep missions: no wire, no thread.

Each implements its ``hal`` interface straight on the :class:`~sim_hal.world.world.World`
and advances only when the simulation loop calls its ``tick(t)``, so one caller can
step world, sensors and firmware in turn on one clock (docs/sim.md, "Lockstep").
The wire-level rig (:mod:`sim_hal.rig`) is the faithful one; this one is for sweeps.
"""
