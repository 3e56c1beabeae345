"""pipeline.figures: the one registry of the report's figures.

Compared with: the registry itself (names, titles, captions and costs are views
of FIGURES, not copies) and a stand-in draw function put into it.
"""
import dataclasses
import types

import pandas as pd

from pipeline import figures


def test_the_views_are_the_registry_in_report_order():
    assert figures.FIGURE_NAMES == tuple(figures.FIGURES) == (
        "montage", "spacetime", "existence", "slip_profiles", "force_trace")
    for name, spec in figures.FIGURES.items():
        assert spec.name == name and spec.title and spec.caption.endswith(".") and spec.cost >= 1
        assert figures.FIGURE_TITLES[name] == spec.title
        assert figures.FIGURE_CAPTIONS[name] == spec.caption
        assert figures.DRAW_COST[name] == spec.cost


def test_make_figure_draws_with_the_registered_function(monkeypatch):
    seen = {}

    def draw(result):
        seen["result"] = result
        return "a figure"

    spec = dataclasses.replace(figures.FIGURES["existence"], draw=draw)
    monkeypatch.setitem(figures.FIGURES, "existence", spec)
    result = types.SimpleNamespace(waves=pd.DataFrame(), parameters={})
    assert figures.make_figure("existence", result) == "a figure" and seen["result"] is result


def test_caption_adds_the_traces_sentence_only_when_traces_are_drawn():
    bare = types.SimpleNamespace(measurement=types.SimpleNamespace(lines=[], tracks=None))
    assert figures.caption("spacetime", bare) == figures.FIGURES["spacetime"].caption
    assert figures.caption("no such figure") == ""
