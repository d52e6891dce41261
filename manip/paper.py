"""What the paper reports, in one place: its figures' expert weights and object assignments
(Figs 6, 8, 10, 12), which of its figure numbers each experiment's figures take, the size of
the somatic input (eqn 7), and its Section 6 claims in its own words. Figures, the report,
the claims and both schemes read these; nothing here is computed."""

N_SOMATIC = 4  # samples of the somatic input (eqn 7): the four latest completed 2 ms samples

# What the paper reports (Figs 6, 8, 10, 12): expert weights (x_d'', x_d', x_d) after learning,
# and which expert (1-based) each object went to.
PAPER = {
    "gating-somatic": {"figure": "Fig. 6", "weights": [[8.1, 2.5, 0.87], [5.0, 6.9, 4.0], [0.97, 1.9, 8.0]],
                       "expert_of": {"alpha": 3, "beta": 2, "gamma": 1}},
    "gating-visual": {"figure": "Fig. 8", "weights": [[4.3, 3.0, -0.34], [1.2, 2.0, 8.0], [8.0, 3.0, 0.99]],
                      "expert_of": {"alpha": 2, "alpha*": 2, "gamma": 3}},
    "gating-both": {"figure": "Fig. 10", "weights": [[8.1, 2.4, 0.8], [5.1, 6.9, 4.0], [1.0, 1.9, 8.0]],
                    "expert_of": {"alpha": 3, "beta*": 2, "gamma": 1}},
    "unknown": {"figure": "Fig. 12", "weights": [[8.1, 2.5, 0.87], [5.0, 6.9, 4.0], [0.97, 1.9, 8.0]],
                "expert_of": {"alpha'": 3, "beta'": 2, "gamma'": 1}},
}

# Figure numbers per experiment: (before learning, after learning, Figs 4-5 exist, table).
FIGURE_NUMBERS = {
    "gating-somatic": (3, 7, True, 6), "gating-visual": (3, 9, True, 8), "gating-both": (3, 11, True, 10),
    "unknown": (None, 13, False, 12), "custom": (3, 7, True, 6),
    "monolithic-somatic": (3, 7, False, None), "monolithic-both": (3, 11, False, None),
}

# Section 6's discussion claims (manip.study.claims measures them)
SECTION6 = {
    "6.2": "exact target commands learn faster: FEL was \"about five times slower\" (one preliminary run)",
    "6.3": "a gating network handles a limited number of objects, set by the number of experts and σ; "
           "the estimation network is \"a more satisfactory solution\"",
    "6.4": "a single network \"will not be successful because the network has too many degrees of freedom\"",
}
SECTION6_RATIO = 5.0  # 6.2: FEL was "about five times slower" than learning from exact targets

# Section 5's expectation for learned Psi (manip.study.report's "Learned Psi" measures it)
SECTION5_LEARNED_PSI = ("\"We expect that these preprocessings are obtained for each expert network and that the "
                        "parameters, M, B, K, will be compellingly represented as the estimation network outputs by "
                        "using the constraint of the limited number of estimation-network outputs.\"")
