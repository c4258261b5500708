"""Classification of healthy-rotor sets before flight (mode and hover feasibility)."""

from __future__ import annotations

import collections

import pytest

from octoftc.campaign import all_masks, classify_mask


def test_all_eight_is_full_and_hovers():
    c = classify_mask("11111111")
    assert c.mode == "full"
    assert c.hover_feasible and c.hover_full and c.hover_level
    assert c.predicted == "hover"
    assert c.trim_max_rpm == pytest.approx(4368.0, abs=1.0)  # Table 2 hover speed


def test_case4_set_is_no_yaw():
    c = classify_mask("00010011")  # rotors {4, 7, 8}
    assert c.mode == "no-yaw"
    assert c.hover_feasible and c.hover_level and not c.hover_full
    assert c.predicted == "hover"
    assert c.trim_max_rpm == pytest.approx(8736.0, abs=1.0)  # two rotors carry it, rotor 7 at 0 (E3)


def test_case5_set_is_roll_only():
    c = classify_mask("10001000")  # rotors {1, 5}
    assert c.mode == "roll-only"
    assert c.hover_feasible and c.predicted == "hover"


@pytest.mark.parametrize("mask", ["11000000", "01100000", "00000011", "10000001"])
def test_two_adjacent_rotors_cannot_hover(mask):
    c = classify_mask(mask)
    assert c.mode == "roll-only"
    assert not c.hover_feasible and not c.hover_level
    assert c.predicted == "no-hover"
    assert "roll and pitch" in c.reason


def test_single_rotor_is_uncontrollable():
    c = classify_mask("00100000")
    assert c.mode == "none" and c.predicted == "no-hover" and not c.hover_feasible


def test_full_rank_but_yaw_unbalanced_is_spin_only():
    # rotors 1, 2, 3, 5: three of spin + and one of spin -; yaw cannot be zeroed with
    # non-negative speeds, but a level hover exists while spinning
    c = classify_mask("11101000")
    assert c.mode == "full"
    assert c.predicted == "spin-only"
    assert c.hover_level and not c.hover_full and not c.hover_feasible


def test_rotor_speed_limit_makes_hover_infeasible():
    c = classify_mask("10001000", rotor_speed_max_rpm=8000.0)  # needs 8736 rpm
    assert not c.hover_feasible and "limit" in c.reason
    assert classify_mask("11111111", rotor_speed_max_rpm=8000.0).hover_feasible


def test_counts_over_all_255_sets():
    masks = all_masks()
    assert len(masks) == 255 and len(set(masks)) == 255
    cnt = collections.Counter(classify_mask(m).predicted for m in masks)
    # ring geometry of E3: 143 sets can hold a level hover in their mode, 48 only while
    # spinning (full rank, yaw unbalanceable), 64 not at all
    assert cnt == {"hover": 143, "spin-only": 48, "no-hover": 64}
    pairs = [m for m in masks if m.count("1") == 2 and classify_mask(m).hover_feasible]
    assert sorted(pairs) == sorted(["10001000", "01000100", "00100010", "00010001"])  # opposite pairs only


def test_disk_cache_returns_what_the_analysis_computed(tmp_path, monkeypatch):
    """A relaxed set (the SLSQP search runs) is kept on disk; a fresh memory
    cache then reads it without running the analysis, and gets the same fields bit for bit."""
    import importlib

    from octoftc import _numba

    C = importlib.import_module("octoftc.campaign.classify")  # the module (the package exports a function of that name)

    monkeypatch.setenv("OCTOFTC_CACHE_DIR", str(tmp_path))
    mask = "11100000"  # rotors 1-3 healthy: only a relaxed hover
    C.classify_cached.cache_clear()
    first = classify_mask(mask)
    assert first.hover_class == "relaxed"
    files = list((_numba.cache_dir() / "classify").glob("*.json"))
    assert len(files) == 1 and str(tmp_path) in str(files[0])

    def no_analysis(*a, **k):
        raise AssertionError("the analysis ran although its result was on disk")

    monkeypatch.setattr(C, "analyse_hover", no_analysis)
    C.classify_cached.cache_clear()
    again = classify_mask(mask)
    assert again.to_dict().keys() == first.to_dict().keys()
    for k, v in first.to_dict().items():
        w = again.to_dict()[k]
        assert (v == w) or (v != v and w != w), k  # NaN equals NaN here
    # a torn file is not trusted: the analysis runs again (here: it would raise)
    files[0].write_text("{")
    C.classify_cached.cache_clear()
    with pytest.raises(AssertionError, match="analysis ran"):
        classify_mask(mask)
    # and with the disk cache off nothing is read or written
    monkeypatch.setenv("OCTOFTC_CLASSIFY_CACHE", "0")
    files[0].unlink()
    C.classify_cached.cache_clear()
    with pytest.raises(AssertionError, match="analysis ran"):
        classify_mask(mask)
    assert not list((_numba.cache_dir() / "classify").glob("*.json"))
    C.classify_cached.cache_clear()
