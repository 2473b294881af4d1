"""Visualisation: replays in meshcat, report pages, and the matplotlib figures.

``import elbowsat.viz`` imports none of meshcat or matplotlib: each submodule imports them when
it draws. :mod:`~elbowsat.viz.replay` replays runs live or as a report page
(:mod:`~elbowsat.viz.page`, whose plots come from :mod:`~elbowsat.viz.report`);
:mod:`~elbowsat.viz.runs` finds the runs, their robots and meshes; :mod:`~elbowsat.viz.scene` lays
out, animates and frames the robots, which :mod:`~elbowsat.viz.shapes` draws;
:mod:`~elbowsat.viz.server` is meshcat's server on the loopback; and :mod:`~elbowsat.viz.plotting`
draws Figs 2–6 with matplotlib. A URDF's ``package://`` meshes are resolved by the robot's own
:mod:`elbowsat.models.meshes`, which the robot's geometry uses too.
"""
