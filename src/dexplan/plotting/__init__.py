"""Figures (the only part of dexplan that imports matplotlib).

Plotting functions consume results (:class:`~dexplan.maps.MapSet`,
:class:`~dexplan.mechanics.GraspAnalysis`, plans) and return matplotlib
:class:`~matplotlib.figure.Figure` objects; they never compute mechanics
themselves beyond what drawing needs, never print, and never use ``pyplot`` (no
global state: figures can be made in any thread, without a GUI backend).

- :func:`plot_labels`: labels on both sheets (paper fig. 2)
- :func:`plot_valid_region`: the valid region, its components and holes (fig. 3)
- :func:`plot_quantity`: mu_max (fig. 4), velocity margin (fig. 6), a normal force
  (fig. 7) or a joint torque (fig. 8) over the valid region
- :func:`draw_configuration`: the hand and object at one configuration (fig. 1)
- :func:`plot_cell_atlas`, :func:`plot_formation_graph`: contact formations' valid
  regions with the transitions between them, and their graph
- :func:`plot_path_profile`: every path's values against arc length
- :func:`plot_pareto`: a plan's Pareto front of length against a bottleneck
- :func:`save_figure`: write a figure as PNG atomically

Examples
--------
>>> from dexplan.model import default_scene
>>> from dexplan.maps import compute_maps
>>> fig = plot_labels(compute_maps(default_scene(), grid=21))
>>> len(fig.axes)
2
"""

from dexplan.plotting._common import save_figure
from dexplan.plotting.cells import plot_cell_atlas, plot_formation_graph
from dexplan.plotting.hand import draw_configuration
from dexplan.plotting.maps import QUANTITIES, plot_labels, plot_quantity, plot_valid_region
from dexplan.plotting.modes import plot_mode_map
from dexplan.plotting.muspace import plot_equal_mu, plot_mu_slices
from dexplan.plotting.pareto import plot_pareto
from dexplan.plotting.profile import plot_path_profile
from dexplan.plotting.sweep import plot_sweep_best, plot_sweep_measures

__all__ = [
    "QUANTITIES",
    "draw_configuration",
    "plot_cell_atlas",
    "plot_equal_mu",
    "plot_formation_graph",
    "plot_labels",
    "plot_mode_map",
    "plot_mu_slices",
    "plot_pareto",
    "plot_path_profile",
    "plot_quantity",
    "plot_sweep_best",
    "plot_sweep_measures",
    "plot_valid_region",
    "save_figure",
]
