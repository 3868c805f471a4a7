"""Whatever the bytes, the loader answers with a mission or with InputError lines —
never another exception (the CLI must never show a traceback)."""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavmission.config.loader import load_mission, load_mission_text
from uavmission.errors import InputError

MISSIONS = sorted((Path(__file__).resolve().parents[2] / "missions").glob("*.yaml"))
# Fragments spliced into valid missions: YAML syntax, hazards and explicit tags.
INSERTS = (
    ("-", ":", "[", "]", "{", "}", "x", "0", "'", "#", "*a", "&a ", ".nan", "1e9", "-e", ".e")
    + ("!!", "- ", "!!int ", "!!bool ", "!!float ", "!!timestamp ", "!!binary ")
    + ("\t", "\n", " ", "")
)
SETTINGS = settings(
    max_examples=100,
    deadline=None,
    derandomize=True,  # the same examples on every run: CI results are reproducible
    suppress_health_check=[HealthCheck.too_slow],
)


def check(text: str) -> None:
    try:
        load_mission_text(text, "fuzz.yaml")
    except InputError as exc:
        assert exc.problems
        for p in exc.problems:
            assert p.file == "fuzz.yaml" and p.message and "\n" not in p.message
            assert p.line is None or 1 <= p.line <= text.count("\n") + 2


@SETTINGS
@given(
    index=st.integers(0, len(MISSIONS) - 1),
    edits=st.lists(
        st.tuples(
            st.floats(0, 1),
            st.integers(0, 8),
            st.sampled_from(INSERTS),
        ),
        min_size=1,
        max_size=4,
    ),
)
def test_mutated_missions_never_crash(index: int, edits: list[tuple[float, int, str]]) -> None:
    text = MISSIONS[index].read_text("utf-8")
    for where, cut, insert in edits:
        at = int(where * len(text))
        text = text[:at] + insert + text[at + cut :]
    check(text)


@SETTINGS
@given(st.text(max_size=300))
def test_arbitrary_text_never_crashes(text: str) -> None:
    check(text)


@SETTINGS
@given(st.binary(max_size=200))
def test_arbitrary_bytes_never_crash(tmp_path_factory, data: bytes) -> None:
    path = tmp_path_factory.mktemp("fuzz") / "m.yaml"
    path.write_bytes(data)
    try:
        load_mission(path)
    except InputError as exc:
        assert all(p.file == str(path) for p in exc.problems)
