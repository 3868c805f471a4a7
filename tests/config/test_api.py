"""api.validate results and api.mission's byte-for-byte copy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uavmission.api.mission import copy_mission, open_mission
from uavmission.api.validate import validate_missions

from .texts import MINIMAL


def test_validate_missions_results(tmp_path: Path) -> None:
    good = tmp_path / "good.yaml"
    good.write_text(
        MINIMAL + "    - {weight: 3.0, mean: [1, 2], sigma: [2.0, 0.5], angle_deg: 120}\n"
        "area: {polygon: [[0, 0], [10, 0], [10, 8], [0, 8]]}\n",
        encoding="utf-8",
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text(MINIMAL.replace("weight: 1.0", "weight: -1"), encoding="utf-8")
    ok, ko = validate_missions([good, bad])
    assert ok.ok and ok.problems == [] and ok.path == good
    s = ok.summary
    assert [c.weight_normalised for c in s.components] == pytest.approx([0.25, 0.75])
    assert s.weight_sum == pytest.approx(4.0)
    c = s.components[1]
    # the major axis of sigma [2, 0.5] at 120° lies at 120° - 180° = -60° in (-90, 90]
    assert (c.sigma_major, c.sigma_minor, c.angle_deg) == pytest.approx((2.0, 0.5, -60.0))
    assert s.components[0].sigma_major == pytest.approx(np.sqrt(2.0))
    assert s.area.kind == "polygon" and s.area.area_m2 == pytest.approx(80.0)
    assert s.area.bounds == (0.0, 0.0, 10.0, 8.0)
    assert s.planner.steps == round(s.planner.duration / s.planner.sample_time)
    assert s.start == (1.0, 1.0, 0.0, 0.0)
    assert not ko.ok and ko.summary is None
    assert [p.path for p in ko.problems] == ["map.components[0].weight"]


def test_copy_mission_is_byte_for_byte(tmp_path: Path) -> None:
    raw = ("# ünïcode comment\r\n" + MINIMAL.replace("\n", "\r\n")).encode("utf-8")
    src = tmp_path / "m.yaml"
    src.write_bytes(raw)
    target = copy_mission(open_mission(src), tmp_path / "run")
    assert target == tmp_path / "run" / "mission.yaml"
    assert target.read_bytes() == raw
