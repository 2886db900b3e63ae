"""Views of a flight: the 3-D replay of a run directory (``replay``), Rerun logging of a flight
(``rerun_log``), zenoh → Rerun for a live swarm (``monitor_bridge``) and ``gcs replay``
(``cli``).  docs/VIEW.md describes them.

Nothing here is imported by the flight code: ``gcs fly``, ``gcs monitor`` and ``gcs report``
call in through a few lines each (see docs/VIEW.md, "Hooks").
"""
