"""Study scripts: each module has ``main(out_dir, seed, quick) -> dict`` and writes PNG figures plus
the numbers behind them into ``out_dir``. ``hsiopt reproduce`` runs them into ``paper_figs/``.

Run one directly with ``python -m studies.<name> [--out DIR] [--seed S] [--quick]``.
"""

#: Studies that regenerate the paper's figures and table, in the paper's order.
PAPER_STUDIES = (
    "formation_fill",   # Fig. "Formation Specifier" (polygon -> M agents)
    "paper_planner",    # Fig. HID illustration and Fig. 'sim_results' (plan, switching cost, e^f, e^c)
    "tracing_test",     # Fig. "movement accuracy" and Table 1 (pentagon tracing, mouse vs wearable)
)

#: Studies that go beyond the paper.
EXTRA_STUDIES = (
    "stability_map",    # Theorem 1 bound vs the exact stable k_p range
    "decoder_accuracy", # gesture decoding: feature sets, HMM vs per-window classifier
    "dslqr_pruning",    # switched-LQR set sizes and suboptimality vs epsilon
    "scaling",          # run time against M: fill, graph, J_CON, controller step, planning
    "myo_link",         # Myo BLE link: lost samples and time-stamp error vs packet loss
)

ALL_STUDIES = PAPER_STUDIES + EXTRA_STUDIES
