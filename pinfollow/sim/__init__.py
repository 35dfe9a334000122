"""The simulation: a scenario, the kinematic loop, its record, the metrics and plots.

:mod:`.scenario` holds everything a run needs; :mod:`.loop` is the forward-Euler loop of
the paper (observe, command, integrate); :mod:`.trajectory` its record and CSV contract;
:mod:`.metrics` and :mod:`.conditioning` the paper's metrics and the stall detection;
:mod:`.noise` the sensor model; :mod:`.memory` what a run needs in memory;
:mod:`.plotting` the trajectory figure; :mod:`.outputs` names a run's files and writes and
reads a run folder as one unit.

Layer: imports :mod:`pinfollow.control`, the agents, :mod:`pinfollow.law`,
:mod:`pinfollow.models`, :mod:`pinfollow.files` and below; nothing of YAML or the viewer.
"""
