"""The paper's published figures (Sec. V), to print beside ours. Path lengths are in local
states; times in seconds on the authors' machine (not stated), stairs with 10 steps."""

TABLE_I = {
    "time_s": [27.1, 4.5, 4.2, 3.9, 3.9],
    "path_states": [430, 402, 400, 399, 399],
    "requests": [76, 3, 3, 1, 1],
    "total_time_s": 39.7,
}
"""Table I: autonomous learning on the 10-step stairs, per iteration."""

TABLE_II = {
    "time_s": [6.6, 5.8, 4.9, 4.5, 4.4, 4.5],
    "path_states": [487, 472, 470, 471, 470, 470],
    "requests": [10, 4, 5, 2, 1, 1],
    "iter1_time_cut_text_pct": 32.3,
    "total_time_ratio_text_pct": 66.16,
    "path_longer_by_states_text": 71,
}
"""Table II: one operator's box during iteration 1. The text's "32.3 % less iteration-1 time"
does not match the tables (27.1 s -> 6.6 s is 75.6 % less, about 4x), nor does its "total time
66.16 % of the autonomous one" (30.7 s / 39.7 s is 77 %); "71 states longer" (470 - 399) holds."""

FIG9 = {
    "guided": {
        "final_states": 1266.1,
        "mean_iteration_time_s": 15.623,
        "requests": 183.14,
        "learned_weights": 183.143,
    },
    "autonomous": {
        "final_states": 1187,
        "mean_iteration_time_s": 24.252,
        "requests": 397,
        "learned_weights": 314,
    },
    "participants": 10,
}
"""Fig. 9 (text): means over ten participants against one autonomous run."""
