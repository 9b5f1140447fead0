"""Table I of the paper: success rate and dynamic grasping time (s), 7 objects x 100 trials.

Keys: robot -> method -> scenario -> (success, grasp_time_s). Method names are ours
(``rm`` = Ours (R+M), ``reach`` = Ours (Reachability), ``motion`` = Ours (Motion-aware),
``baseline``, ``noseed`` = No Traj. seeding, ``nopred`` = No Prediction).
"""

from __future__ import annotations

from dyngrasp.pipeline.methods import TABLE1_METHODS

SCENARIOS = ("linear", "obstacles", "slab", "zmotion", "varyspeed", "circular", "sinusoid")
METHODS = TABLE1_METHODS
METHOD_LABELS = {
    "rm": "Ours (R+M)",
    "reach": "Ours (Reachability)",
    "motion": "Ours (Motion-aware)",
    "baseline": "Baseline",
    "noseed": "No Traj. seeding",
    "nopred": "No Prediction",
}


def _rows(text: str) -> dict[str, dict[str, tuple[float, float]]]:
    out = {}
    for line, method in zip(text.strip().splitlines(), METHODS, strict=True):
        cells = line.split()
        out[method] = {
            s: (float(cells[2 * i]), float(cells[2 * i + 1])) for i, s in enumerate(SCENARIOS)
        }
    return out


PAPER_TABLE1: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "mico": _rows(
        """
0.799 10.23 0.796 11.43 0.781 21.92 0.814 10.39 0.869 9.988 0.875 10.38 0.895 8.661
0.802 10.21 0.795 10.13 0.759 19.91 0.806 9.836 0.836 9.609 0.861 9.421 0.867 7.857
0.722 15.30 0.780 14.37 0.697 25.07 0.710 14.61 0.819 14.45 0.857 15.43 0.827 13.19
0.439 23.85 0.419 24.15 0.431 38.12 0.430 23.19 0.610 25.72 0.716 24.89 0.643 20.22
0.769 10.61 0.777 10.83 0.706 22.29 0.800 10.41 0.827 10.23 0.857 10.01 0.827 8.588
0.610 12.91 0.614 13.30 0.609 25.84 0.737 12.60 0.761 11.96 0.767 13.11 0.807 9.045
"""
    ),
    "ur5": _rows(
        """
0.874 8.134 0.854 9.104 0.748 19.86 0.858 8.166 0.917 7.895 0.909 8.311 0.946 9.243
0.857 8.730 0.841 9.646 0.652 18.52 0.872 8.864 0.907 8.748 0.890 9.512 0.925 8.608
0.744 9.976 0.752 9.896 0.675 19.86 0.717 10.47 0.854 8.935 0.840 10.68 0.930 9.645
0.676 12.64 0.576 13.63 0.606 22.89 0.659 12.65 0.788 12.84 0.810 14.09 0.716 17.19
0.849 9.107 0.810 10.22 0.631 20.01 0.836 9.047 0.906 8.859 0.899 9.610 0.904 11.17
0.284 10.31 0.269 11.41 0.457 20.04 0.261 10.89 0.344 10.44 0.594 9.891 0.310 11.96
"""
    ),
}
