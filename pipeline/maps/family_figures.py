"""Figures of the BSLIP family against the conservative model (docs/bslip_family.md).

``python -m pipeline.maps.family_figures --out docs/figures`` writes

- ``family_grf.png/.svg`` and ``family_grf.json``: one leg's vertical and fore–aft GRF over
  the stance on balanced orbits (conservative; 7 % lengthening by the angle and the time law;
  lengthening with stiffness change) at a quail-like point of the paper's regressions
  (Table 2 at GR 1.5: k̂ 5.05, φ0 64.4°), with shape measures (peak position, skewness,
  flatness);
- with ``--conservative MAP.nc --variant MAP.nc`` (and ``--conservative-attack``,
  ``--variant-attack`` for fixed attack): ``family_domain.png/.svg`` and
  ``family_domain.json``, the periodic domain and its stability in the (k̂, angle)
  projection, conservative beside variant, for each policy.

The variant maps come from the scan engine::

    groundrun map --evaluator pipeline.maps.family_eval:evaluate_chunk --n 24 --out fam24.nc
    groundrun map --evaluator pipeline.maps.family_eval:evaluate_chunk --policy attack \\
        --alpha0-range 24 66 --n 24 --out fam_attack24.nc
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from pipeline.bslip import fixed_point_at_gr
from pipeline.bslip.family.fixed_point import balanced_fixed_point
from pipeline.bslip.family.model import FamilyParams
from pipeline.bslip.family.simulate import orbit_stance, shape_measures
from pipeline.scan import load_scan

#: The quail-like point: the paper's Table 2 regressions at GR 1.5.
QUAIL_GR = 1.5


def quail_point(gr: float = QUAIL_GR) -> tuple[float, float]:
    """(k̂, φ0 in degrees) of the paper's regressions k̂ = 1.21 GR + 3.24, φ0 = 10.12 GR + 49.2."""
    return 1.21 * gr + 3.24, 10.12 * gr + 49.2


def grf_variants(k_hat: float, contact_time: float) -> list[tuple[str, FamilyParams]]:
    """The members compared in the GRF figure."""
    return [
        ("conservative", FamilyParams(k_hat)),
        ("ε 0.07, angle law", FamilyParams(k_hat, epsilon=0.07)),
        (
            "ε 0.07, time law",
            FamilyParams(k_hat, epsilon=0.07, profile="time", tau_hat=contact_time),
        ),
        ("ε 0.07, η −0.3", FamilyParams(k_hat, epsilon=0.07, eta=-0.3)),
        ("ε 0.07, η +0.3", FamilyParams(k_hat, epsilon=0.07, eta=0.3)),
    ]


def grf_curves(gr: float = QUAIL_GR) -> dict:
    """Balanced orbits and their stance GRF at the quail-like point; a JSON-ready dict."""

    k_hat, phi0 = quail_point(gr)
    base = fixed_point_at_gr(k_hat, gr=gr, phi0_deg=phi0)
    if base.status != "ok":
        raise RuntimeError(f"no conservative orbit at k_hat {k_hat}, phi0 {phi0}: {base.status}")
    energy = base.y_hat + base.gr**2 / 2 + base.psi**2 / 2
    rows = []
    for label, params in grf_variants(k_hat, base.contact_time):
        fp = balanced_fixed_point(
            params,
            angle_deg=phi0,
            energy_hat=energy,
            conservative=(base.x_rel_hat, base.y_hat, base.gr),
        )
        row = {"label": label, "params": params.to_dict(), "status": fp.status}
        if fp.status == "ok":
            st = orbit_stance(fp.params, angle_deg=phi0, z=fp.z)
            row.update(
                c_hat=fp.params.c_hat,
                stability=fp.stability,
                abs_lambda=fp.abs_lambda,
                contact_time=st.contact_time,
                leg_length_change=float(st.length[-1] / st.length[0] - 1.0),
                vertical=shape_measures(st.fraction, st.fy),
                fraction=st.fraction.tolist(),
                fy=st.fy.tolist(),
                fx=st.fx.tolist(),
            )
        rows.append(row)
    return {"k_hat": k_hat, "phi0_deg": phi0, "gr": gr, "energy_hat": energy, "orbits": rows}


def _save(fig, out_dir: Path, stem: str) -> list[Path]:
    paths = []
    for ext in ("png", "svg"):
        path = out_dir / f"{stem}.{ext}"
        fd, tmp = tempfile.mkstemp(dir=out_dir, suffix=f".{ext}")
        os.close(fd)
        fig.savefig(tmp, dpi=150, format=ext)
        os.replace(tmp, path)
        paths.append(path)
    return paths


def _write_json(path: Path, data: dict) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".json")
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, path)


def plot_grf(data: dict, out_dir: Path) -> list[Path]:
    """Fig. 2A-like panels: vertical and fore–aft GRF (body weights) over the stance fraction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for row in data["orbits"]:
        if row["status"] != "ok":
            continue
        v = row["vertical"]
        label = (
            f"{row['label']} (ĉ {row['c_hat']:.3f}; peak {v['peak_fraction']:.2f}, "
            f"skew {v['skewness']:+.3f}, flat {v['flatness']:.3f})"
        )
        axes[0].plot(row["fraction"], row["fy"], label=label)
        axes[1].plot(row["fraction"], row["fx"], label=row["label"])
    x = np.linspace(0, 1, 101)
    peak = max(max(r["fy"]) for r in data["orbits"] if r["status"] == "ok")
    axes[0].plot(x, peak * np.sin(np.pi * x), "k:", lw=1, label="half-sine, same peak")
    axes[0].set_ylabel("vertical GRF of one leg (body weights)")
    axes[1].set_ylabel("fore–aft GRF (body weights, + forward)")
    for ax in axes:
        ax.set_xlabel("stance (touch-down 0 → take-off 1)")
        ax.axvline(0.5, color="0.8", lw=0.8)
    axes[0].legend(fontsize=6, loc="lower center")
    fig.suptitle(
        f"Balanced orbits at k̂ {data['k_hat']:.2f}, φ0 {data['phi0_deg']:.1f}°, "
        f"Ê {data['energy_hat']:.2f} (conservative GR {data['gr']})",
        fontsize=9,
    )
    fig.tight_layout()
    paths = _save(fig, out_dir, "family_grf")
    plt.close(fig)
    return paths


def domain_summary(ds, *, stable_var: str = "stability") -> dict:
    """Counts of a map: orbits, share stable, median max|λ|."""
    exists = np.asarray(ds["exists"].values, dtype=bool)
    stab = np.asarray(ds[stable_var].values).astype(str)[exists]
    lam = np.asarray(ds["abs_lambda"].values, dtype=float)[exists]
    n = int(exists.sum())
    stable = int(np.isin(stab, ["stable_spiral", "stable_node"]).sum())
    return {
        "n_points": int(exists.size),
        "n_periodic": n,
        "n_stable": stable,
        "stable_share": stable / n if n else math.nan,
        "abs_lambda_median": float(np.nanmedian(lam)) if n else math.nan,
        "abs_lambda_p05": float(np.nanpercentile(lam, 5)) if n else math.nan,
        "stability_counts": {k: int(v) for k, v in zip(*np.unique(stab, return_counts=True))},
    }


def plot_domain(maps: dict, out_dir: Path) -> list[Path]:
    """(k̂, angle) projections: share of the Ê axis with an orbit, and share of those stable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in ("conservative, fixed aperture", "variant, fixed aperture",
                         "conservative, fixed attack", "variant, fixed attack") if n in maps]  # fmt: skip
    fig, axes = plt.subplots(
        2, len(names), figsize=(3.6 * len(names), 7.0), squeeze=False, layout="constrained"
    )
    for j, name in enumerate(names):
        ds = maps[name]
        angle = "phi0_deg" if "phi0_deg" in ds.dims else "alpha0_deg"
        exists = ds["exists"].transpose("k_hat", angle, "energy_hat").values.astype(bool)
        stab = ds["stability"].transpose("k_hat", angle, "energy_hat").values.astype(str)
        stable = exists & np.isin(stab, ["stable_spiral", "stable_node"])
        share = exists.mean(axis=2)
        n = exists.sum(axis=2)
        stable_share = np.where(n > 0, stable.sum(axis=2) / np.maximum(n, 1), np.nan)
        extent = [
            float(ds[angle].min()),
            float(ds[angle].max()),
            float(ds.k_hat.min()),
            float(ds.k_hat.max()),
        ]
        im0 = axes[0, j].imshow(
            share, origin="lower", aspect="auto", extent=extent, vmin=0, vmax=1, cmap="Greys"
        )
        im1 = axes[1, j].imshow(
            stable_share,
            origin="lower",
            aspect="auto",
            extent=extent,
            vmin=0,
            vmax=1,
            cmap="RdYlGn",
        )
        axes[0, j].set_title(f"{name}\n{int(exists.sum())} periodic points", fontsize=8)
        axes[1, j].set_title(f"{int(stable.sum())} stable", fontsize=8)
        for ax in axes[:, j]:
            ax.set_xlabel("φ0 (deg)" if angle == "phi0_deg" else "α0 (deg)")
            ax.set_ylabel("k̂")
    fig.colorbar(im0, ax=axes[0, :].tolist(), label="share of Ê samples with an orbit", shrink=0.8)
    fig.colorbar(im1, ax=axes[1, :].tolist(), label="share of those orbits stable", shrink=0.8)
    paths = _save(fig, out_dir, "family_domain")
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pipeline.maps.family_figures", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--conservative", type=Path, help="conservative fixed-aperture map (.nc)")
    parser.add_argument("--variant", type=Path, help="family fixed-aperture map (.nc)")
    parser.add_argument(
        "--conservative-attack", type=Path, help="conservative fixed-attack map (.nc)"
    )
    parser.add_argument("--variant-attack", type=Path, help="family fixed-attack map (.nc)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    data = grf_curves()
    plot_grf(data, args.out)
    _write_json(args.out / "family_grf.json", data)
    if args.conservative and args.variant:
        maps = {
            "conservative, fixed aperture": load_scan(args.conservative),
            "variant, fixed aperture": load_scan(args.variant),
        }
        if args.conservative_attack and args.variant_attack:
            maps["conservative, fixed attack"] = load_scan(args.conservative_attack)
            maps["variant, fixed attack"] = load_scan(args.variant_attack)
        plot_domain(maps, args.out)
        summary = {name: domain_summary(ds) for name, ds in maps.items()}
        for name, ds in maps.items():
            if "variant" in name:
                summary[name]["options"] = json.loads(ds.attrs.get("options", "{}"))
                summary[name]["status_counts"] = {
                    k: int(v)
                    for k, v in zip(*np.unique(ds["status"].values.astype(str), return_counts=True))
                }
        _write_json(args.out / "family_domain.json", summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
