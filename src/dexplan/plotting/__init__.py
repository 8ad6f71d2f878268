"""Figures (the only part of dexplan that imports matplotlib).

Plotting functions consume results (:class:`~dexplan.maps.MapSet`,
:class:`~dexplan.mechanics.GraspAnalysis`, plans) and return matplotlib artists
(figures); they never compute mechanics themselves beyond what drawing needs.
"""
