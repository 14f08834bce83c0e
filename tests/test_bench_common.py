"""bench/common.py's before/after runner: the two codes alternate within each round and item."""

from pathlib import Path

from bench.common import ROOT, before_and_after


def test_before_and_after_alternates_the_codes_round_by_round(tmp_path: Path) -> None:
    calls: list[tuple[Path, object]] = []
    reports: list[tuple[int, object, int]] = []

    def measure(folder: Path, item: object) -> str:
        calls.append((folder, item))
        return f"{folder.name}:{item}:{len(calls)}"

    samples = before_and_after(
        tmp_path,
        2,
        measure,
        ("drl1", "drl4"),
        report=lambda round_number, item, by: reports.append((round_number, item, len(by["after"]))),
    )
    before = tmp_path.resolve()
    expected = [
        (before, "drl1"),
        (ROOT, "drl1"),
        (before, "drl4"),
        (ROOT, "drl4"),
    ]
    assert calls == expected * 2
    assert samples["drl1"] == {
        "before": [f"{before.name}:drl1:1", f"{before.name}:drl1:5"],
        "after": [f"{ROOT.name}:drl1:2", f"{ROOT.name}:drl1:6"],
    }
    assert reports == [(1, "drl1", 1), (1, "drl4", 1), (2, "drl1", 2), (2, "drl4", 2)]


def test_before_and_after_with_one_item_by_default(tmp_path: Path) -> None:
    samples = before_and_after(tmp_path, 3, lambda folder, item: (folder, item))
    assert list(samples) == [None]
    assert samples[None]["before"] == [(tmp_path.resolve(), None)] * 3
    assert samples[None]["after"] == [(ROOT, None)] * 3


def test_cpu_per_call_calls_until_the_seconds_are_spent() -> None:
    """At least two calls, and calls until their CPU time reaches the seconds asked; the mean per call."""
    from bench.common import cpu_per_call

    calls = []

    def burn() -> None:
        calls.append(sum(i * i for i in range(20_000)))

    per_call = cpu_per_call(burn, 0.02)
    assert len(calls) >= 2 and per_call > 0
    assert per_call * len(calls) >= 0.02
    assert cpu_per_call(burn, 0.0) > 0 and len(calls) >= 4  # two more, however few the seconds
