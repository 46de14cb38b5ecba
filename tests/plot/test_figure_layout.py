"""What the figures and the report's player show: one p99, the worst frame inside the axes, poses
spread over the clip, legends off the data, the frames the arrow keys step."""

from __future__ import annotations

import numpy as np
import pytest

import keyposes as kp


def test_the_p99_has_one_definition_in_the_report_and_the_errors_figure(sample_motion):
    from keyposes import plot, report

    ex = kp.extract(sample_motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=8)))
    e = ex.result.errors
    d = np.linalg.norm(ex.rebuilt_positions - ex.positions, axis=-1)
    assert e.position_p99_cm == pytest.approx(np.percentile(d, 99))  # every joint in every frame
    fig = plot.plot_errors(ex)
    assert f"p99 {e.position_p99_cm:.3g} cm over every joint in every frame" in fig.axes[1].get_title().replace(
        "\n", " "
    )
    html = report.render_report(ex, settings={}, versions={}, figures=False)
    assert "mean and p99 over frames" not in html
    assert "p99 and max are taken over every joint in every frame used" in html


def test_the_player_says_how_many_frames_the_arrow_keys_step(sample_motion):
    from keyposes import report

    ex = kp.extract(sample_motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=5)))
    html = report.render_report(ex, settings={}, versions={}, figures=False, max_player_frames=100)
    assert "every 4th frame" in html and "the arrow keys step 4 frames" in html and "4th" in html
    assert "3th" not in report.render_report(ex, settings={}, versions={}, figures=False, max_player_frames=115)
    html = report.render_report(ex, settings={}, versions={}, figures=False)
    assert "The arrow keys step one frame." in html


def test_the_errors_figure_notes_the_worst_frame_inside_its_axes(sample_motion):
    from keyposes import plot

    ex = kp.extract(sample_motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=8)))
    fig = plot.plot_errors(ex)
    fig.draw_without_rendering()
    for ax in fig.axes[:2]:
        (note,) = [t for t in ax.texts if t.get_gid() == "worst_note"]
        nb, ab, lb = note.get_window_extent(), ax.get_window_extent(), ax.get_legend().get_window_extent()
        assert ab.x0 <= nb.x0 and nb.x1 <= ab.x1 and ab.y0 <= nb.y0 and nb.y1 <= ab.y1
        assert not nb.overlaps(lb)
    assert "slerp" in fig.axes[1].get_title()


def test_poses_are_spread_over_the_clip_and_their_number_chosen(sample_motion):
    from keyposes import plot

    ex = kp.extract(sample_motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=60)))
    ax = plot.plot_poses(ex, max_poses=10)
    labels = [int(t.get_text()) for t in ax.texts if t.get_text().isdigit()]
    assert len(labels) == 10 and labels[0] == 1 and labels[-1] == 343


def test_marker_poses_are_upright_and_not_spaced_by_outliers():
    from keyposes import plot
    from keyposes.body import up_axis

    rng = np.random.default_rng(0)
    n = 200
    t = np.arange(n)
    leg = np.stack([np.zeros(6), np.zeros(6), np.linspace(2, 40, 6)], axis=1)  # z up, cm
    sway = 8.0 * np.sin(t / 15.0)  # a walk sways sideways as it goes forward
    P = leg[None] + np.stack([t * 1.0, sway, 0 * t], axis=1)[:, None] + rng.normal(0, 0.5, (n, 6, 3))
    P[:, 0] = P[0, 0]  # a marker lost at once and held where it was seen: metres from the rest later
    assert up_axis(P) == 2
    motion = kp.Motion(
        values=P.reshape(n, -1) * 10,
        frame_time=0.01,
        skeleton=None,
        source="m.c3d",
        format="c3d",
        length_unit="mm",
        cm_per_unit=0.1,
        markers=tuple(f"m{i}" for i in range(6)),
        channel_names=tuple(f"m{i}.{a}" for i in range(6) for a in "XYZ"),
    )
    ex = kp.extract(motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=6)))
    ax = plot.plot_poses(ex)
    assert "apart" not in ax.get_xlabel() and ax.get_legend() is None
    assert "20 cm" in ax.get_ylabel()  # a bar that fits 40 cm of leg, not 1 m
    x0, x1 = ax.get_xlim()
    assert x1 - x0 < 600  # 6 poses spaced by the leg's width, not by the held marker (>1.5 m away)


def test_long_clip_curves_keep_the_legend_off_the_data(sample_motion):
    from keyposes import plot

    ex = kp.extract(sample_motion, kp.Settings(method="curves", embedding="pca", budget=kp.Budget(n_keys=60)))
    ax = plot.plot_curves(ex)
    ax.figure.draw_without_rendering()
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
