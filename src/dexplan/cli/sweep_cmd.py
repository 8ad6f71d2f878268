"""``dexplan sweep``: measure every design of a sweep spec on a Dask cluster."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from dexplan.cli._common import info

#: Measures drawn in measures.png when they have values.
FIGURE_MEASURES = (
    "valid_fraction_pos",
    "valid_fraction_neg",
    "components_pos",
    "mu_max_max_pos",
    "best_mu",
    "best_margin_deg",
    "formations_valid",
)
#: Designs drawn in best_designs.png.
BEST_SHOWN = 4


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "sweep",
        parents=common,
        help="measure every design of a sweep spec on a Dask cluster (resumable)",
        description=(
            "Measure every design of a sweep spec (a base scene and [vary]: dotted scene "
            "keys and their values) on a Dask cluster: valid area, components and holes per "
            "sheet, ranges of every quantity, best bottleneck mu and margin from start to "
            "goal, formations. One parquet row per design in DIR/results.parquet; running "
            "the same command again resumes."
        ),
    )
    p.add_argument("spec", metavar="SPEC", help="sweep spec (TOML)")
    p.add_argument("--out", metavar="DIR", default="dexplan-sweep", help="the sweep's folder")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="a running Dask scheduler (tcp://host:port); default: a local cluster",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="local worker processes, one thread each (default: the number of cores)",
    )
    p.add_argument(
        "--batch", type=int, default=None, metavar="K", help="designs per task (default 2)"
    )
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.set_defaults(run=run_sweep_cmd)


def _best(rows: list[dict[str, Any]], measure: str) -> list[dict[str, Any]]:
    ok = [r for r in rows if r["status"] == "ok" and r.get(measure) is not None]
    return sorted(ok, key=lambda r: -float(r[measure]))


def _title(row: dict[str, Any], keys: list[str], measure: str) -> str:
    from dexplan.plotting.sweep import _label

    vals = ", ".join(f"{k} = {_label(row[k])}" for k in keys)
    return f"design {row['design']}: {vals}\n{measure} = {row[measure]:.4g}"


def write_figures(spec: Any, rows: list[dict[str, Any]], out: Path, measure: str) -> list[str]:
    """measures.png and best_designs.png (maps of the best designs recomputed)."""
    from dexplan import plotting
    from dexplan.maps import compute_maps
    from dexplan.model import scene_from_dict
    from dexplan.sweep import apply_overrides

    keys = spec.keys
    columns = {k: [r[k] for r in rows] for k in rows[0]} if rows else {}
    measures = [m for m in FIGURE_MEASURES if any(v is not None for v in columns.get(m, []))]
    written = []
    if rows and measures:
        fig = plotting.plot_sweep_measures(columns, keys, measures)
        plotting.save_figure(fig, out / "measures.png")
        written.append("measures.png")
    best = _best(rows, measure)[:BEST_SHOWN]
    if best:
        items = []
        for r in best:
            values = {k: r[k] for k in keys}
            scene = scene_from_dict(apply_overrides(spec.base, values))
            maps = compute_maps(scene, grid=spec.grid, mu=0.0)
            items.append((_title(r, keys, measure), maps))
        sheet = "+" if measure.endswith("_pos") or not measure.endswith("_neg") else "-"
        plotting.save_figure(plotting.plot_sweep_best(items, sheet=sheet), out / "best_designs.png")
        written.append("best_designs.png")
    return written


def run_sweep_cmd(args: argparse.Namespace) -> int:
    """Run ``dexplan sweep``."""
    from dexplan.sweep import load_spec
    from dexplan.sweep.runner import run_sweep

    spec = load_spec(args.spec)
    out = Path(args.out)
    bar: Any = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if args.quiet:
            return
        if bar is None:
            from tqdm import tqdm

            bar = tqdm(
                total=total, desc="sweep", unit="design", file=sys.stderr, leave=False, disable=None
            )
        bar.update(done - bar.n)

    def dashboard(address: str) -> None:
        info(args, f"Dask dashboard: {address}")

    try:
        result = run_sweep(
            spec,
            out,
            scheduler=args.scheduler,
            workers=args.workers,
            batch=args.batch,
            progress=progress,
            on_dashboard=dashboard,
        )
    finally:
        if bar is not None:
            bar.close()
    rows = result.table.to_pylist()
    n_ok = sum(1 for r in rows if r["status"] == "ok")
    rate = 60.0 * result.computed / result.seconds if result.seconds > 0 else 0.0
    print(
        f"sweep {args.spec}: {result.designs} designs ({n_ok} ok, "
        f"{result.designs - n_ok} errors), {result.computed} computed now, "
        f"{result.skipped} already in {out}/, in {result.seconds:.1f} s "
        f"({rate:.0f} designs/min, {result.workers} workers, batch {result.batch})"
    )
    if result.duplicates:
        info(args, f"  {result.duplicates} designs equal to earlier ones were measured once")
    measure = "best_mu" if spec.start is not None else "valid_fraction_pos"
    for r in _best(rows, measure)[:3]:
        vals = ", ".join(f"{k} = {r[k]}" for k in spec.keys)
        info(args, f"  best {measure} {r[measure]:.4g}: design {r['design']} ({vals})")
    written = ["sweep.json", "parts/", "results.parquet"]
    if not args.no_figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            info(args, "  no figures: matplotlib is not installed")
        else:
            written += write_figures(spec, rows, out, measure)
    info(args, f"  wrote {', '.join(written)} -> {out}/")
    return 0
