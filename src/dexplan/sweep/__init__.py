"""Design sweeps: many variants of a scene, measured on a Dask cluster, stored as parquet.

* :mod:`.spec` - :func:`load_spec`, :func:`parse_spec`: the TOML spec (base scene,
  settings, ``[vary]``), every bad entry refused naming its key (:class:`SweepError`);
* :mod:`.designs` - :func:`expand_designs`: the designs, each validated by the scene
  reader and keyed by the sha256 of its canonical scene TOML;
* :mod:`.measures` - :func:`measure_scene`, :func:`measure_batch`: what is measured of a
  design (maps, regions, ranges, plans, formations), with the library's functions;
* :mod:`.store` - :class:`SweepStore`: the resumable folder (``sweep.json``, one parquet
  part per finished batch, ``results.parquet``);
* :mod:`.runner` - :func:`run_sweep`: the designs on a Dask cluster (a local one of
  processes by default), resuming what a folder already holds.

Dask and pyarrow (the extra ``dexplan[sweep]``) are imported only where they are used.
"""

from dexplan.sweep.designs import Design, apply_overrides, design_values, expand_designs
from dexplan.sweep.measures import MEASURE_COLUMNS, measure_batch, measure_columns, measure_scene
from dexplan.sweep.spec import SPEC_KEYS, SweepError, SweepSpec, load_spec, parse_spec

__all__ = [
    "MEASURE_COLUMNS",
    "SPEC_KEYS",
    "Design",
    "SweepError",
    "SweepSpec",
    "apply_overrides",
    "design_values",
    "expand_designs",
    "load_spec",
    "measure_batch",
    "measure_columns",
    "measure_scene",
    "parse_spec",
]
