"""The paper's reported numbers (Kroemer & Sukhatme, Sec. V-B and V-C), for side-by-side tables.

Fractions for the feature-selection scores (means over the nine skills and ten repetitions),
centimetres for the goal-prediction errors (means over the skills). The paper gives no mean
accuracy for the uniform prior ("both of the priors result in high accuracies"): None.
"""

PAPER = {
    "feature_selection": {
        "meta": {"precision": 0.489, "recall": 0.649, "accuracy": 0.892},
        "uniform": {"precision": 0.1836, "recall": 0.057, "accuracy": None},
    },
    "goal_prediction": {
        "ground_truth": {"rmse_cm": 4.33},
        "meta": {"rmse_cm": 6.34},
        "uniform": {"rmse_cm": 9.86},
        "all": {"rmse_cm": 11.9},
    },
    "execution": {"meta": {"success": 0.778}},  # the real PR2, Sec. V-C
    "relevant_fraction": 0.0997,
    # the world's structure (Sec. V-B): on average M = 27 features per skill component
    # ("5 × 27 × 3 = 405 parameters per skill", 375 to 465 → M = 25 … 31), i.e. 27 / 6 = 4.5
    # parts per scene (six features per part), 9.97 % of the features relevant
    "world": {"parts_per_scene": 4.5, "features_per_component": 27.0,
              "features_per_component_range": (25, 31), "relevant_fraction": 0.0997},
    "execution_success": 0.778,
}
