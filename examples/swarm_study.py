"""A study of your own from Python: sweep M and the robot count, get xarray results back.

Run from the repository root: ``python examples/swarm_study.py [OUT_DIR]``. The experiment is a
plain mapping with the same keys as an experiment file (docs/swarm.md); ``report: generic`` plots
any measure against one or two axes. Without OUT_DIR the files go to a temporary folder.
"""

import sys
import tempfile

from robot_runtime import api

STUDY = {
    "name": "m-and-robots",
    "title": "Robots within 12 m for M x robot count (d_c = 8 m, 300 s)",
    "report": "generic",
    "measure": "within",
    "reps": 8,
    "base": {
        "swarm": {"duration_s": 300, "distances_m": [8, 12]},
        "control": {"work_area_radius_m": 8, "divisor_D": 1000},
    },
    "axes": [
        {"name": "M", "key": "control.multiplier_M", "values": [2, 6, 10]},
        {"name": "robots", "key": "swarm.robots", "values": [5, 10]},
    ],
}


def main(out: str) -> None:
    study = api.run_study(STUDY, seed=3, out=out)  # checks the layout, simulates, writes out/NAME/seed-3/
    share = study.array("within_fraction")  # an xarray DataArray, dims ("M", "robots", "rep", "dr")
    mean, ci = api.mean_ci(share, "rep")
    print(f"{study.name}: {share.dims} {share.shape}, {study.wall_time_s:.1f} s")
    print("share of the swarm within 12 m (mean ± 95 % CI):")
    for m in share.coords["M"].values:
        cells = [
            f"N = {n}: {float(mean.sel(M=m, robots=n, dr=12.0)):.2f} ± {float(ci.sel(M=m, robots=n, dr=12.0)):.2f}"
            for n in share.coords["robots"].values
        ]
        print(f"  M = {m:>2}: " + ", ".join(cells))
    table = study.to_dataframe()  # the tidy table of NAME-runs.csv, as pandas
    at_12 = table[(table.measure == "within_fraction") & (table.dr_m == 12.0)]
    print(
        f"tidy table: {len(table)} rows; mean share within 12 m by M:",
        at_12.groupby("M")["value"].mean().round(2).to_dict(),
    )
    print("provenance:", {k: study.provenance[k] for k in ("version", "seed", "reps")})


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="robot-runtime-"))
