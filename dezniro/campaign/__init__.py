"""Campaigns of runs: sweeps over grids and seeds (``plan``, ``sweep``, ``aggregate``) on a backend of
``dezniro.workers``, and automatic tuning with scipy (``tune``); ``cli`` has ``run-sweep`` and ``run-tune``."""
