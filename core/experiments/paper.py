"""The paper's published numbers (docs/algorithm.md cites the paper), to print beside ours.

Table 8 comes out of the text extraction scrambled; the reading below puts, for each row, the
smaller number of each pair under "optimisation performance" (Em, a fraction) and the larger
under "robustness" (Ef = Ne*T/Nmax, in iteration-seconds per iteration): the only reading where
ESACO's Ef of 0.536 matches its Table 5/6 figures (7 iterations x 3.83 s / 50 = 0.536).
"""

from __future__ import annotations

# Table 4: (length cm, time s, collision 0/1) per run 1..15.
TABLE4 = {
    "ACO": [
        (77.578, 5.88, 1),
        (71.360, 5.97, 1),
        (66.419, 6.04, 1),
        (65.941, 5.80, 1),
        (65.251, 6.04, 1),
        (53.940, 6.15, 0),
        (67.345, 5.70, 0),
        (65.769, 5.89, 0),
        (58.946, 5.77, 0),
        (67.966, 5.93, 1),
        (56.137, 5.87, 0),
        (69.015, 5.84, 1),
        (67.211, 6.12, 1),
        (60.441, 5.88, 0),
        (56.629, 5.57, 0),
    ],
    "EACO": [
        (59.715, 4.94, 0),
        (59.417, 5.00, 1),
        (56.471, 5.08, 1),
        (64.170, 5.16, 1),
        (60.892, 5.22, 0),
        (57.029, 5.00, 0),
        (57.299, 4.70, 0),
        (63.915, 4.93, 0),
        (61.429, 5.21, 1),
        (58.223, 4.81, 1),
        (60.055, 4.87, 0),
        (63.581, 5.11, 0),
        (55.239, 4.83, 1),
        (49.596, 4.86, 0),
        (62.153, 5.19, 0),
    ],
    "ESACO": [
        (52.604, 3.68, 0),
        (51.640, 3.74, 0),
        (46.402, 3.85, 1),
        (51.686, 3.93, 1),
        (52.141, 3.91, 0),
        (50.338, 3.79, 0),
        (49.065, 3.73, 0),
        (54.120, 3.66, 0),
        (52.596, 3.76, 1),
        (48.880, 3.80, 0),
        (52.369, 3.93, 0),
        (56.266, 3.93, 0),
        (46.398, 3.92, 1),
        (42.020, 3.83, 0),
        (50.596, 4.01, 0),
    ],
}

# Table 5: min length, mean length, std length (cm), mean time, std time (s).
TABLE5 = {
    "ACO": (53.940, 64.663, 6.133, 5.897, 0.150),
    "EACO": (49.596, 59.279, 3.726, 4.994, 0.158),
    "ESACO": (42.020, 50.475, 3.409, 3.831, 0.101),
}

# Table 7: scene -> method -> (min length cm, mean time s, successes of 15, total energy J).
TABLE7 = {
    1: {
        "ACO": (67.354, 8.012, 11, 726.298),
        "EACO": (52.681, 6.584, 12, 668.594),
        "ESACO": (49.323, 5.746, 14, 596.261),
    },
    2: {
        "ACO": (89.252, 8.623, 12, 823.154),
        "EACO": (80.541, 7.258, 13, 769.329),
        "ESACO": (68.422, 6.567, 14, 630.468),
    },
}

# Table 8: method -> (Em scene 1, Ef scene 1, Em scene 2, Ef scene 2), read as the docstring says.
TABLE8 = {
    "GA": (0.169, 2.943, 0.203, 2.477),
    "PSO": (0.198, 1.449, 0.192, 1.781),
    "GWO": (0.216, 2.396, 0.122, 1.154),
    "WOA": (0.167, 1.352, 0.178, 2.134),
    "EACO": (0.017, 1.069, 0.141, 1.022),
    "ESACO": (0.094, 0.536, 0.109, 1.006),
}

# Section 5.2 / Fig. 10: time to complete the path (s) and total motor energy (J), paper scene.
FIG10 = {"ACO": (3.576, 524.998), "EACO": (2.784, 350.803), "ESACO": (2.664, 319.184)}

# Section 4.2: iterations to the best fitness (Table 6 convergence curves): "the best path is
# obtained at 30 iterations" (ACO), "best fitness in 11 iterations" (EACO), "in 7" (ESACO).
ITERATIONS_TO_BEST = {"ACO": 30, "EACO": 11, "ESACO": 7}
