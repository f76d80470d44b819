"""The novel object set (sim/novel.py): the split, its guard, the filter table, colours."""

import pytest

from camproj.sim import novel
from camproj.sim.library import known_name, library_names, library_object, object_set


def test_numbers_below_600_are_refused_unless_asked_for():
    with pytest.raises(AssertionError):
        novel.novel_spec("novel_599")
    with pytest.raises(AssertionError):
        novel.novel_urdf(12)
    with pytest.raises(AssertionError):
        library_object("novel_042", (0.0, 0.0))
    assert novel.novel_urdf(12, reserved=True) == "random_urdfs/012/012.urdf"
    assert not known_name("novel_100")


def test_splits_are_disjoint_and_in_range():
    tune, test = novel.novel_numbers("tune"), novel.novel_numbers("test")
    assert tune and test
    assert all(700 <= n <= 999 for n in tune) and all(600 <= n <= 699 for n in test)
    assert set(object_set("all")) == set(library_names()) | {f"novel_{n}" for n in test}
    with pytest.raises(ValueError):
        novel.novel_numbers("reserved")


def test_the_kept_table_matches_a_fresh_survey():
    table = novel._table()
    kept = [n for n in novel.novel_numbers("tune")][:2]
    dropped = [int(k) for k, r in table.items() if not r["kept"] and int(k) >= 700][:2]
    fresh = novel.survey(kept + dropped)
    for n in kept + dropped:
        assert fresh[str(n)]["kept"] == table[str(n)]["kept"]
        assert fresh[str(n)]["extent_m"] == pytest.approx(table[str(n)]["extent_m"], abs=1e-3)


def test_kept_objects_fit_the_gripper_and_table():
    for n in novel.novel_numbers("test"):
        r = novel._table()[str(n)]
        sx, sy, h = r["extent_m"]
        assert min(sx, sy) <= 0.07 and max(sx, sy) <= 0.14 and h <= 0.15
        assert r["tilt_deg"] < novel.MAX_TILT_DEG


def test_colours_are_seeded_and_from_the_palette():
    assert novel.novel_colour(700) == novel.novel_colour(700)
    for n in range(700, 720):
        rgb = novel.novel_colour(n)[:3]

        def jittered(base, rgb=rgb):
            # one brightness factor for all three channels, read off the largest unclipped one
            i = max((k for k in range(3) if rgb[k] < 0.999), key=lambda k: base[k])
            s = rgb[i] / base[i]
            return 0.919 <= s <= 1.081 and all(
                abs(c - min(1.0, b * s)) < 2e-3 for c, b in zip(rgb, base)
            )

        assert any(jittered(base) for base in novel.PALETTE), (n, rgb)
    colours = {tuple(novel.novel_colour(n)) for n in range(700, 760)}
    assert len(colours) > 10
    spec = novel.novel_spec("novel_700")
    assert spec["scale"] == novel.SCALE and spec["rgba"][3] == 1.0
