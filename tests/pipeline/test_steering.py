"""pipeline.steering: the user's lines, frame range and region.

Compared with: fractions computed by hand from the strip's edge lines
(row = a + b·x), and ROI files written by roifile (the package Fiji users
exchange ROIs with) holding known coordinates.
"""
import numpy as np
import pytest
import roifile

from pipeline.errors import ConfigError, ParameterError
from pipeline.masks import Channel
from pipeline.steering import (Crop, UserLines, line_fractions, parse_crop, parse_fractions,
                               parse_frame_range, parse_rows, read_imagej_rois, shift_segments)

# a strip tilted by atan(0.02) ≈ 1.15°, 40 px wide at column 0
TILTED = Channel(top_a=10.0, top_b=0.02, bottom_a=50.0, bottom_b=0.02, width=301, height=80)


def test_parsers_accept_what_the_help_shows():
    assert parse_fractions("0.2,0.5, 0.8") == (0.2, 0.5, 0.8)
    assert parse_rows("20,32") == (20.0, 32.0)
    assert parse_frame_range("100:2000") == slice(100, 2000)
    assert parse_frame_range(":-50") == slice(None, -50)
    assert parse_crop("0:512,16:80") == Crop(0, 512, 16, 80)


@pytest.mark.parametrize("parse, text, message", [
    (parse_fractions, "0.2,1.0", "not inside the strip"),
    (parse_fractions, "0.2,0.2", "twice"),
    (parse_fractions, "a,b", "not a comma-separated"),
    (parse_fractions, "", "one or more"),
    (parse_rows, "-3", "negative"),
    (parse_frame_range, "100", "START:STOP"),
    (parse_frame_range, "1:2:3", "START:STOP"),
    (parse_frame_range, "a:b", "whole frame numbers"),
    (parse_crop, "0:10", "X0:X1,Y0:Y1"),
    (parse_crop, "10:0,0:5", "X0 < X1"),
])
def test_parsers_refuse_bad_text_in_one_line(parse, text, message):
    with pytest.raises(ParameterError, match=message):
        parse(text)


def test_rows_are_read_at_the_middle_column_of_a_tilted_strip():
    # middle column x = 150: top 13, bottom 53 -> row 23 is 1/4 of the way, row 43 is 3/4
    assert line_fractions(TILTED, UserLines(rows=(23.0, 43.0), source="--line-rows")) == (0.25, 0.75)


def test_a_drawn_line_is_the_fraction_at_its_midpoint():
    # a line along the strip through (100, 22) and (200, 24): midpoint (150, 23) -> 0.25
    seg = ((100.0, 22.0), (200.0, 24.0))
    assert line_fractions(TILTED, UserLines(segments=(seg,), source="rois.zip")) == (0.25,)


def test_lines_outside_the_strip_or_across_it_are_refused():
    with pytest.raises(ParameterError, match="outside the contact strip"):
        line_fractions(TILTED, UserLines(rows=(60.0,), source="--line-rows"))
    with pytest.raises(ParameterError, match="along the strip"):
        line_fractions(TILTED, UserLines(segments=(((150, 15), (152, 50)),), source="rois.zip"))


def test_no_choice_gives_the_default_lines():
    assert line_fractions(TILTED, None) == (0.25, 0.5, 0.75)


def test_roiset_lines_and_rectangle(tmp_path):
    path = tmp_path / "RoiSet.zip"
    line = roifile.ImagejRoi(roitype=roifile.ROI_TYPE.LINE, x1=10.5, y1=30.0, x2=290.0, y2=35.5, name="P-line")
    rect = roifile.ImagejRoi(roitype=roifile.ROI_TYPE.RECT, left=4, top=6, right=300, bottom=70, name="region")
    roifile.roiwrite(path, [line, rect])
    lines, crop = read_imagej_rois(path)
    assert crop == Crop(4, 300, 6, 70)
    assert lines.segments == (((10.5, 30.0), (290.0, 35.5)),)
    moved = shift_segments(lines, crop)
    assert moved.segments == (((6.5, 24.0), (286.0, 29.5)),)


def test_roi_file_problems_name_the_file(tmp_path):
    oval = tmp_path / "oval.roi"
    roifile.ImagejRoi(roitype=roifile.ROI_TYPE.OVAL, left=1, top=1, right=9, bottom=9).tofile(oval)
    with pytest.raises(ConfigError, match="oval ROI"):
        read_imagej_rois(oval)
    junk = tmp_path / "junk.roi"
    junk.write_bytes(b"not a roi")
    with pytest.raises(ConfigError, match="junk.roi"):
        read_imagej_rois(junk)
