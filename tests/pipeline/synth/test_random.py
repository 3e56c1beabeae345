"""Random configurations (pipeline.synth.random): plausible, valid and within the stated ranges."""
from __future__ import annotations


def test_random_configs_are_plausible():
    """Drawn configurations stay in the experiment's ranges and their waves are measurable (truth only, no render)."""
    from pipeline.synth import build, random_config

    kinds = set()
    for seed in range(25):
        cfg = random_config(seed, max_frames=300)
        _, _, truth = build(cfg)
        kinds.add(truth["motion"])
        assert 0.05e-3 <= cfg.v0_m_s <= 2e-3 and 3 <= cfg.snr <= 60 and cfg.n_frames <= 300
        for w in truth["waves"]:
            assert w["n_frames_visible"] >= 8 and w["crosses_whole_view"]
            assert (w["c_m_s"] > 0) == (w["branch"] == "+")
            assert abs(w["v0_over_c"]) < 0.2
    assert kinds == {"waves", "sticking", "steady"}
    assert all(w.branch == "-" for w in random_config(1, branch="-").waves)
    assert random_config(1, branch="none").waves == []
