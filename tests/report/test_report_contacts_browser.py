"""The report's contact lane in Chromium: one lane per foot joint under the key marks, one bar
per contact span, each on the timeline's frame axis (measured on screen)."""

from __future__ import annotations

import pytest

from keyposes import report
from keyposes.contacts import clip_contacts

from builders import chromium_context, marker_extraction, synthetic_extraction

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def page_and_clips(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("contacts_browser")
    clips = [synthetic_extraction(n_frames=240, source="walk/feet.bvh"), marker_extraction()]
    path = report.write_report(
        clips, tmp / "report.html", settings={}, versions={"keyposes": "test"}, figures=False, max_player_frames=100
    )
    errors = []
    with chromium_context(tmp / "profile") as context:
        page = context.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type in ("error", "warning") else None)
        page.goto(path.as_uri())
        page.wait_for_function("document.querySelectorAll('.kp-lane').length > 0")
        yield page, clips, errors, tmp


def test_lanes_hold_every_span_on_the_key_axis(page_and_clips):
    page, clips, errors, tmp = page_and_clips
    assert errors == []
    ex = clips[0]
    c = clip_contacts(ex.clip)
    player = page.locator("section.clip", has_text="feet.bvh").locator(".kp-player")
    lanes = player.locator(".kp-lane")
    assert [lanes.nth(i).get_attribute("data-lane") for i in range(lanes.count())] == [*c.names, "jump apexes", "holds"]
    n = ex.clip.n_frames
    tl = player.locator(".kp-timeline").bounding_box()
    inner = player.locator(".kp-errcanvas").bounding_box()  # the timeline's inside (its border excluded)
    assert abs(tl["x"] + 1 - inner["x"]) < 1.01

    def x_of(frame):
        return inner["x"] + frame / (n - 1) * inner["width"]

    for i, name in enumerate(c.names):
        bars = lanes.nth(i).locator(".kp-contact")
        spans = c.spans()[name]
        assert bars.count() == len(spans) > 0
        for k, (a, b) in enumerate(spans):
            box = bars.nth(k).bounding_box()
            assert abs(box["x"] - x_of(a - 0.5)) < 1.5 and abs(box["x"] + box["width"] - x_of(b + 0.5)) < 1.5
    # the key marks sit on the same axis: a key's line is where its frame is in the lanes
    line = player.locator(".kp-key-line").nth(3).bounding_box()
    key = int(ex.key_rows[3])
    assert abs(line["x"] + line["width"] / 2 - x_of(key)) < 1.5
    # the lanes are under the timeline, not over it
    assert player.locator(".kp-contacts").bounding_box()["y"] >= tl["y"] + tl["height"] - 1
    assert player.locator(".kp-apex").count() == len(c.apexes)
    player.screenshot(path=str(tmp / "contacts_lane.png"))


def test_marker_clip_without_feet_says_so(page_and_clips):
    page, clips, _, _ = page_and_clips
    c = clip_contacts(clips[1].clip)
    lanes = page.locator(".kp-player").nth(1).locator(".kp-lane")
    if c.has_feet:
        assert lanes.count() == len(c.names) + 2
    else:
        assert lanes.nth(0).inner_text() == c.note
