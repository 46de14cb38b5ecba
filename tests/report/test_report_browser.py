"""The report in a real browser: the player draws, key marks jump, nothing is fetched or run.

Needs headless Chromium: Debian's ``/usr/bin/chromium`` (``apt-get install -y chromium``) or
the path in ``KEYPOSES_CHROMIUM``, driven by Playwright's Python package.
"""

from __future__ import annotations

import pytest

from keyposes import report

from builders import (
    HOSTILE_SOURCE,
    chromium_context,
    hostile_joints,
    marker_extraction,
    synthetic_comparison,
    synthetic_extraction,
)

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def browser_page(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("browser")
    clips = [
        synthetic_comparison(source=HOSTILE_SOURCE, joint_names=hostile_joints(), scale=3.0),
        synthetic_extraction(n_frames=240, source="b/plain.bvh"),
        marker_extraction(),  # no skeleton, gaps
    ]
    path = report.write_report(
        clips,
        tmp / "report.html",
        settings={"n_keys": 16},
        versions={"keyposes": "test"},
        figures=False,
        max_player_frames=100,
    )
    events = {"console": [], "failed": [], "requests": []}
    with chromium_context(tmp / "profile") as context:
        page = context.new_page()
        page.on("console", lambda m: events["console"].append((m.type, m.text)))
        page.on("pageerror", lambda e: events["console"].append(("pageerror", str(e))))
        page.on("requestfailed", lambda r: events["failed"].append(r.url))
        page.on("request", lambda r: events["requests"].append(r.url))
        page.goto(path.as_uri())
        page.wait_for_function("document.querySelectorAll('.kp-player .kp-key').length > 0")
        yield page, events, clips, tmp


def test_loads_without_errors_or_fetches(browser_page):
    page, events, _, tmp = browser_page
    assert [c for c in events["console"] if c[0] in ("error", "pageerror", "warning")] == []
    assert events["failed"] == []
    assert all(url.startswith(("file://", "data:")) for url in events["requests"]), events["requests"]
    page.screenshot(path=str(tmp / "report.png"), full_page=False)
    assert (tmp / "report.png").stat().st_size > 1000


def test_hostile_names_did_not_run(browser_page):
    page, *_ = browser_page
    assert page.evaluate("typeof window.__pwned") == "undefined"
    # ... and are shown as text.
    assert "<script>window.__pwned=1</script>" in page.locator("#summary table").inner_text()


def _ink(page, player):
    """Pixels of the player's canvas that are not white."""
    return page.evaluate(
        """(el) => { const c = el.querySelector('.kp-canvas');
                     const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                     let n = 0;
                     for (let i = 0; i < d.length; i += 4) if (d[i] < 230 || d[i+1] < 230 || d[i+2] < 230) n++;
                     return n; }""",
        player.element_handle(),
    )


def test_every_player_draws(browser_page):
    page, _, clips, _ = browser_page
    players = page.locator(".kp-player")
    assert players.count() == len(clips)
    for i in range(players.count()):
        assert _ink(page, players.nth(i)) > 400


def test_clicking_a_key_mark_jumps_to_that_frame(browser_page):
    page, _, clips, tmp = browser_page
    # plain.bvh is subsampled for the player (max_player_frames=100): keys must still land exactly.
    player = page.locator("section.clip", has_text="plain.bvh").locator(".kp-player")
    marks = player.locator(".kp-key")
    ex = clips[1]
    assert marks.count() == len(ex.keys)
    frames = report.player_data(ex, max_frames=100)["frames"]
    before = _ink(page, player)
    for n in (3, len(ex.keys) - 2):
        key = int(ex.key_rows[n])
        mark = marks.nth(n)
        assert mark.get_attribute("data-frame") == str(ex.start + key)
        mark.click()
        assert player.locator(".kp-frame").inner_text() == str(ex.start + key)
        assert player.locator(".kp-slider").input_value() == str(frames.index(key))
        assert player.locator(".kp-keyflag").inner_text() == "key frame"
        assert player.get_attribute("data-frame") == str(ex.start + key)
    assert _ink(page, player) > 0.5 * before
    player.screenshot(path=str(tmp / "player.png"))


def test_slider_and_play_move_the_frame(browser_page):
    page, _, clips, _ = browser_page
    player = page.locator("section.clip", has_text="evil").locator(".kp-player")
    slider = player.locator(".kp-slider")
    slider.fill("0")
    assert player.locator(".kp-frame").inner_text() == str(clips[0].results["curves:tsne"].start)
    player.locator(".kp-play").click()
    page.wait_for_timeout(400)
    player.locator(".kp-play").click()  # pause
    assert player.locator(".kp-play").inner_text() == "Play"
    assert int(player.locator(".kp-frame").inner_text()) > clips[0].results["curves:tsne"].start
    assert player.locator(".kp-poserr").inner_text() not in ("-", "n/a")
