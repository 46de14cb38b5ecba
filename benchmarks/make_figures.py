"""Regenerate the figures in docs/img (and a screenshot of the report) from real CMU clips.

Usage::

    python benchmarks/make_figures.py [--data ../shared/data/cmu] [--out docs/img] [--quick]

Goes through the library only: ``keyposes.io.read``, ``keyposes.comparison.compare`` /
``extract``, ``keyposes.plot`` and ``keyposes.report``. The screenshot needs Playwright and
Chromium at /usr/bin/chromium (or ``KEYPOSES_CHROMIUM``); without them it is skipped.
Takes about a minute or two on two cores (t-SNE on 13_29's 4592 frames is the longest step).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from keyposes import comparison, io, pipeline, plot, report
from keyposes.versions import versions

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("KEYPOSES_CHROMIUM", "/usr/bin/chromium")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# The paper's categories that the developer set has in MotionBuilder BVH: walk, run, dance.
COMPARE = ("02_01.bvh", "09_01.bvh", "05_02.bvh")
LONG = "13_29.bvh"  # the paper's long sequence (Figure 23)


def say(*a):
    print(*a, file=sys.stderr, flush=True)


def screenshot(html: Path, out: Path) -> bool:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        say("playwright absent: no report screenshot")
        return False
    if not Path(CHROMIUM).exists():
        say(f"no Chromium at {CHROMIUM}: no report screenshot")
        return False
    with sync_playwright() as pw, tempfile.TemporaryDirectory() as profile:
        ctx = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=ARGS, viewport={"width": 1240, "height": 1400}
        )
        try:
            page = ctx.new_page()
            page.goto(html.as_uri())
            page.wait_for_function("document.querySelectorAll('.kp-player .kp-key').length > 0")
            page.screenshot(path=str(out.with_name("report_summary.png")))
            player = page.locator(".kp-player").first
            player.locator(".kp-key").nth(4).click()
            page.locator("section.clip").first.scroll_into_view_if_needed()
            page.evaluate("document.querySelector('section.clip').scrollIntoView()")
            page.screenshot(path=str(out))
        finally:
            ctx.close()
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--out", default=str(REPO / "docs" / "img"))
    ap.add_argument("--quick", action="store_true", help="leave out the long clip (13_29)")
    args = ap.parse_args(argv)
    data, out = Path(args.data), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    comparisons = []
    for name in COMPARE:
        say(f"compare {name} ...")
        comparisons.append(comparison.compare(io.read(data / name), error_curves=True))
    walk = comparisons[0]
    ex = walk.results["curves:tsne"]
    plot.save(plot.plot_curves(ex), out / "curves.png")
    plot.save(plot.plot_manifold(ex), out / "manifold.png")
    plot.save(plot.plot_poses(ex), out / "poses.png")
    plot.save(plot.plot_errors(ex, walk), out / "errors.png")
    plot.save(plot.plot_compression(comparisons), out / "compression.png")
    plot.save(plot.plot_mae(comparisons), out / "mae.png")
    if not args.quick:
        say(f"extract {LONG} ...")
        long_ex = pipeline.extract(io.read(data / LONG))
        plot.save(plot.plot_poses(long_ex), out / "poses_long.png")
    with tempfile.TemporaryDirectory() as tmp:
        html = report.write_report(
            comparisons,
            Path(tmp) / "report.html",
            settings={"clips": list(COMPARE), "methods": list(comparison.DEFAULT_METHODS)},
            versions=versions(),
        )
        say(f"report: {html.stat().st_size / 1e6:.1f} MB")
        screenshot(html, out / "report.png")
    say(f"done in {time.perf_counter() - t0:.0f} s -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
