"""The demonstration format: round trip, stacking, and every refusal."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.demonstration import (
    MAX_DEMONSTRATION_STEPS,
    Demonstration,
    DemonstrationError,
    stack_demonstrations,
)


def make_demo(steps: int = 6, **overrides: object) -> Demonstration:
    rng = np.random.default_rng(steps)
    fields: dict[str, object] = {
        "track_seed": 7,
        "start": StartConfig(tile=12, lateral_offset=0.05, heading_offset=-0.1, speed=30.0),
        "tiles": rng.uniform(-1, 1, (steps, 8, 7)).astype(np.float32),
        "indicators": rng.uniform(-1, 1, (steps, 7)).astype(np.float32),
        "actions": np.column_stack(
            [rng.uniform(-1, 1, steps), rng.uniform(0, 1, steps), rng.uniform(0, 1, steps)]
        ).astype(np.float32),
        "source": "teacher:expert",
        "metrics": {"eas": 55.5, "completed": True},
    }
    fields.update(overrides)
    return Demonstration(**fields)  # type: ignore[arg-type]


def raw_npz(**arrays: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def arrays_of(demo: Demonstration) -> dict[str, np.ndarray]:
    return {
        "tiles": demo.tiles,
        "indicators": demo.indicators,
        "actions": demo.actions,
        "metadata": np.array(json.dumps(demo.metadata())),
    }


def test_round_trip_keeps_everything() -> None:
    demo = make_demo()
    back = Demonstration.from_npz(demo.to_npz())
    assert len(back) == len(demo) == 6
    assert back.track_seed == 7 and back.source == "teacher:expert"
    assert back.start == demo.start
    assert back.metrics == {"eas": 55.5, "completed": True}
    for name in ("tiles", "indicators", "actions"):
        np.testing.assert_array_equal(getattr(back, name), getattr(demo, name))
        assert getattr(back, name).dtype == np.float32


def test_round_trip_without_metrics_and_nominal_start() -> None:
    demo = make_demo(steps=1, metrics=None, start=NOMINAL_START, source="human")
    back = Demonstration.from_npz(demo.to_npz())
    assert back.metrics is None and back.start == NOMINAL_START and len(back) == 1


def test_constructor_converts_float64() -> None:
    demo = make_demo(actions=np.zeros((6, 3)))
    assert demo.actions.dtype == np.float32


def test_stack_concatenates_in_order() -> None:
    a, b = make_demo(steps=3), make_demo(steps=5)
    tiles, indicators, actions = stack_demonstrations([a, b])
    assert tiles.shape == (8, 8, 7) and indicators.shape == (8, 7) and actions.shape == (8, 3)
    np.testing.assert_array_equal(actions[3:], b.actions)


def test_stack_refuses_empty() -> None:
    with pytest.raises(DemonstrationError, match="at least one"):
        stack_demonstrations([])


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"actions": np.zeros((6, 2))}, r"actions must have shape \(T, 3\)"),
        ({"tiles": np.zeros((6, 8, 6))}, r"tiles must have shape \(6, 8, 7\)"),
        ({"indicators": np.zeros((5, 7))}, r"indicators must have shape \(6, 7\)"),
        ({"track_seed": -1}, "track_seed"),
        ({"source": ""}, "source"),
        ({"metrics": {"eas": float("nan")}}, "metrics"),
        ({"metrics": [1, 2]}, "metrics must be an object"),
        ({"start": {"tile": 0}}, "start must be a StartConfig"),
    ],
)
def test_constructor_refusals(overrides: dict[str, object], message: str) -> None:
    with pytest.raises(DemonstrationError, match=message):
        make_demo(**overrides)


def test_refuses_empty_and_too_long() -> None:
    with pytest.raises(DemonstrationError, match="empty"):
        make_demo(
            tiles=np.zeros((0, 8, 7)), indicators=np.zeros((0, 7)), actions=np.zeros((0, 3))
        )
    steps = MAX_DEMONSTRATION_STEPS + 1
    with pytest.raises(DemonstrationError, match=f"at most {MAX_DEMONSTRATION_STEPS}"):
        make_demo(
            tiles=np.zeros((steps, 8, 7)),
            indicators=np.zeros((steps, 7)),
            actions=np.zeros((steps, 3)),
        )


@pytest.mark.parametrize(
    ("column", "value", "name"), [(0, 1.5, "steer"), (1, -0.1, "gas"), (2, 2.0, "brake")]
)
def test_refuses_action_out_of_range(column: int, value: float, name: str) -> None:
    actions = np.zeros((6, 3), dtype=np.float32)
    actions[4, column] = value
    with pytest.raises(DemonstrationError, match=rf"'{name}' is .* at step 4; .*must lie in"):
        make_demo(actions=actions)


def test_refuses_non_finite_and_out_of_range_observation() -> None:
    tiles = np.zeros((6, 8, 7), dtype=np.float32)
    tiles[2, 0, 0] = np.nan
    with pytest.raises(DemonstrationError, match="non-finite value .*step 2"):
        make_demo(tiles=tiles)
    indicators = np.zeros((6, 7), dtype=np.float32)
    indicators[0, 0] = 3.0
    with pytest.raises(DemonstrationError, match=r"outside \[-1, 1\]"):
        make_demo(indicators=indicators)


def test_from_npz_refuses_garbage() -> None:
    with pytest.raises(DemonstrationError, match="npz"):
        Demonstration.from_npz(b"not a zip file at all")
    with pytest.raises(DemonstrationError, match="expected npz bytes"):
        Demonstration.from_npz("text")  # type: ignore[arg-type]


def test_from_npz_refuses_wrong_members_and_dtype() -> None:
    arrays = arrays_of(make_demo())
    missing = {k: v for k, v in arrays.items() if k != "indicators"}
    with pytest.raises(DemonstrationError, match="send exactly"):
        Demonstration.from_npz(raw_npz(**missing))
    arrays["actions"] = arrays["actions"].astype(np.float64)
    with pytest.raises(DemonstrationError, match="'actions' has dtype float64; send float32"):
        Demonstration.from_npz(raw_npz(**arrays))


def test_from_npz_never_unpickles() -> None:
    arrays = arrays_of(make_demo())
    arrays["actions"] = np.array([{"evil": 1}], dtype=object)
    with pytest.raises(DemonstrationError, match="without pickles"):
        Demonstration.from_npz(raw_npz(**arrays))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"format": "other"}, "'format'"),
        ({"version": 99}, "'version'"),
        ({"start": {"tile": 0, "speed": 500.0}}, "'start' is invalid: .*speed"),
        ({"start": "tile 0"}, "'start' must be an object"),
        ({"track_seed": "seven"}, "track_seed"),
    ],
)
def test_from_npz_refuses_bad_metadata(change: dict[str, object], message: str) -> None:
    demo = make_demo()
    arrays = arrays_of(demo)
    arrays["metadata"] = np.array(json.dumps({**demo.metadata(), **change}))
    with pytest.raises(DemonstrationError, match=message):
        Demonstration.from_npz(raw_npz(**arrays))


def test_from_npz_refuses_non_json_metadata() -> None:
    arrays = arrays_of(make_demo())
    arrays["metadata"] = np.array("{not json")
    with pytest.raises(DemonstrationError, match="not valid JSON"):
        Demonstration.from_npz(raw_npz(**arrays))
    arrays["metadata"] = np.zeros(3)
    with pytest.raises(DemonstrationError, match="0-d unicode"):
        Demonstration.from_npz(raw_npz(**arrays))


def test_from_npz_refuses_zip_bomb() -> None:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("tiles.npy", b"\0" * (40 * 1024 * 1024))
    with pytest.raises(DemonstrationError, match="expand to"):
        Demonstration.from_npz(buffer.getvalue())


def test_importable_without_gymnasium_or_box2d() -> None:
    code = (
        "import sys, interpretrt.demonstration;"
        "bad = [m for m in ('gymnasium', 'Box2D', 'torch', 'pygame') if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
