"""Live views and recordings in Rerun (``--view``, ``--record FILE.rrd``): look at a gait, don't read it.

``stream.py`` opens a recording (a file, a spawned viewer, or a viewer at an address);
``paths.py`` names every entity, one place; ``blueprint.py`` the default layout; ``scene.py``
the twin's bodies in 3D, moving; ``twin_log.py`` a twin replay logged (simulate, evolve,
adapt, the deploy ghost); ``wire.py`` what simulate's scoring process pipes to its logging
process; ``telemetry_log.py`` deploy's telemetry rows; ``recorder.py`` and
``sink.py`` the deploy recorder, which logs in another process so the play loop pays only a
pipe write; ``emulate.py`` the emulator's hidden world. docs/view.md is the chapter.

Floor 3: it imports the twin, gait, robot and the deploy telemetry's column names; nothing on
the hardware side imports it (deploy exposes a per-row callback the CLI wires here).
"""
