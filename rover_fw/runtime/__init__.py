"""Runtime: the concurrent pipeline, safety supervisor, recorder and ground-station link.

Import the modules directly (nothing heavy is imported here):
``supervisor`` (the only path to ``EscBus.send``; its checks live in ``failsafes/``,
trip bookkeeping in ``trips``), ``recorder`` (one MCAP file per mission; schemas in
``schemas/``) and ``recording`` (``read_recording``). ``docs/safety.md`` describes them.
"""
