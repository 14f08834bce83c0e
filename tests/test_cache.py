"""The on-disk cache: a second load skips parsing; edits miss; damage is ignored."""

from __future__ import annotations

import shutil

import pytest

from hybrid.model import load_task_with_report
from hybrid.model.cache import cache_key, task_from_json, task_to_json

from .conftest import project_paths


def _copy(tmp_path):
    domain, problem = project_paths("kitchen", "make-ramen")
    d, p = tmp_path / "domain.pddl", tmp_path / "problem.pddl"
    shutil.copy(domain, d)
    shutil.copy(problem, p)
    return d, p


def test_second_load_comes_from_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(tmp_path / "cache"))
    d, p = _copy(tmp_path)
    first, report1 = load_task_with_report(d, p)
    assert not report1.cached and "parse" in report1.seconds
    second, report2 = load_task_with_report(d, p)
    assert report2.cached and "parse" not in report2.seconds
    assert first == second
    assert first.atoms == second.atoms and first.operators == second.operators


def test_edit_misses_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(tmp_path / "cache"))
    d, p = _copy(tmp_path)
    load_task_with_report(d, p)
    p.write_text(p.read_text().replace("(on ramen_pack table)", "(on ramen_pack sink)"))
    task, report = load_task_with_report(d, p)
    assert not report.cached
    assert "(on ramen_pack sink)" in task.describe(task.initial_state)


def test_damaged_entry_is_ignored_and_rewritten(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(cache))
    d, p = _copy(tmp_path)
    original, _ = load_task_with_report(d, p)
    (entry,) = cache.glob("*.json")
    entry.write_text("{not json")
    again, report = load_task_with_report(d, p)
    assert not report.cached and again == original
    _, report = load_task_with_report(d, p)
    assert report.cached


def test_cache_off(tmp_path, monkeypatch):
    monkeypatch.setenv("HYBRID_CACHE_DIR", "off")
    d, p = _copy(tmp_path)
    load_task_with_report(d, p)
    _, report = load_task_with_report(d, p)
    assert not report.cached


def test_json_round_trip(boil_water):
    assert task_from_json(task_to_json(boil_water)) == boil_water


@pytest.mark.parametrize(
    "text", ["null", "[]", "3", '"task"', "[" * 100_000 + "]" * 100_000, '{"format": 1}']
)
def test_entry_that_is_not_a_task_is_a_miss_and_rewritten(tmp_path, monkeypatch, text):
    cache = tmp_path / "cache"
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(cache))
    d, p = _copy(tmp_path)
    original, _ = load_task_with_report(d, p)
    (entry,) = cache.glob("*.json")
    entry.write_text(text)
    again, report = load_task_with_report(d, p)
    assert not report.cached and again == original
    assert entry.read_text() != text  # rewritten
    _, report = load_task_with_report(d, p)
    assert report.cached


def test_key_tells_apart_texts_that_only_differ_in_where_a_nul_falls():
    domain = "(define (domain d)) ; end"
    assert cache_key(domain + "\0", "(define (problem p))") != cache_key(domain, "\0(define (problem p))")
    assert cache_key("ab", "c") != cache_key("a", "bc")
    assert cache_key("ab", "c") == cache_key("ab", "c")
