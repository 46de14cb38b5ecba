"""The contacts figure: one key tick per key, one bar per contact span, the apexes; looked
at on the sample (docs/img/contacts.png)."""

from __future__ import annotations

import keyposes as kp
from keyposes.cli import main
from keyposes.contacts import clip_contacts


def _by_gid(fig, gid):
    return [a for ax in fig.axes for a in ax.get_children() if a.get_gid() == gid]


def test_contacts_figure_artists(sample_motion):
    from keyposes.plot import plot_contacts

    ex = kp.extract(sample_motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=9)))
    c = clip_contacts(ex.clip)
    fig = plot_contacts(ex)
    (ticks,) = _by_gid(fig, "keys")
    assert len(ticks.get_segments()) == 9
    # the ticks sit at the keys' file frames
    assert sorted(seg[0][0] for seg in ticks.get_segments()) == list(ex.result.keys)
    for name, spans in c.spans().items():
        (bars,) = _by_gid(fig, f"contacts:{name}")
        assert len(bars.get_paths()) == len(spans) > 0
    (apexes,) = _by_gid(fig, "apexes")
    assert len(apexes.get_offsets()) == len(c.apexes)
    labels = [t.get_text() for t in fig.axes[1].get_yticklabels()]
    assert labels == ["holds", "apexes", *reversed(c.names), "keys"]


def test_plot_kind_contacts_writes_a_png(tmp_path, sample_bvh, capsys):
    out = tmp_path / "feet.png"
    assert (
        main(["plot", str(sample_bvh), "--kind", "contacts", "--method", "uniform", "--keys", "12", "-o", str(out)])
        == 0
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
