"""Known-answer tests for tow_env.params: Table 1 defaults, validation, derived geometry."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tow_env.params import ClampParams, TowingParams

# Table 1 of Lu et al. (2024), typed in here as literals (not read back from the package).
TABLE_1 = {
    "tractor_mass": 1.3e4,
    "tractor_pitch_inertia": 5.4e4,
    "nose_wheel_mass": 400.0,
    "aircraft_mass": 6.0e4,
    "aircraft_pitch_inertia": 4.7e6,
    "main_gear_mass": 2000.0,
    "tractor_cg_to_front_axle": 0.5,
    "tractor_cg_to_rear_axle": 3.5,
    "tractor_cg_to_clamp": 2.0,
    "nose_wheel_to_aircraft_cg": 15.0,
    "main_gear_to_aircraft_cg": 1.0,
    "tractor_front_tyre_stiffness": 4.0e6,
    "tractor_front_tyre_damping": 1000.0,
    "tractor_rear_tyre_stiffness": 5.0e6,
    "tractor_rear_tyre_damping": 1000.0,
    "nose_tyre_stiffness": 2.0e6,
    "nose_tyre_damping": 800.0,
    "nose_gear_stiffness": 2.0e5,
    "nose_gear_damping": 1.0e4,
    "main_gear_stiffness": 1.0e6,
    "main_gear_damping": 4.0e4,
}

MASSES = [
    "tractor_mass",
    "tractor_pitch_inertia",
    "nose_wheel_mass",
    "aircraft_mass",
    "aircraft_pitch_inertia",
    "main_gear_mass",
]
LENGTHS = [
    "tractor_cg_to_front_axle",
    "tractor_cg_to_rear_axle",
    "tractor_cg_to_clamp",
    "nose_wheel_to_aircraft_cg",
    "main_gear_to_aircraft_cg",
]
STIFFNESSES = [
    "tractor_front_tyre_stiffness",
    "tractor_rear_tyre_stiffness",
    "nose_tyre_stiffness",
    "nose_gear_stiffness",
    "main_gear_stiffness",
    "main_tyre_stiffness",
]
DAMPINGS = [
    "tractor_front_tyre_damping",
    "tractor_rear_tyre_damping",
    "nose_tyre_damping",
    "nose_gear_damping",
    "main_gear_damping",
    "main_tyre_damping",
]
POSITIVE = MASSES + LENGTHS + STIFFNESSES + ["gravity", "nose_tyre_exponent"]
NUMERIC = [f.name for f in dataclasses.fields(TowingParams) if f.name not in ("clamp", "cradle", "longitudinal")]


def test_numeric_field_lists_cover_the_dataclass() -> None:
    assert sorted(POSITIVE + DAMPINGS) == sorted(NUMERIC)


@pytest.mark.parametrize("name,value", sorted(TABLE_1.items()))
def test_defaults_equal_table_1(name: str, value: float) -> None:
    assert getattr(TowingParams(), name) == value


def test_default_clamp_and_gravity() -> None:
    p = TowingParams()
    assert p.gravity == 9.81
    assert p.clamp == ClampParams()
    assert (p.clamp.front_angle_deg, p.clamp.rear_angle_deg) == (63.0, 64.0)
    assert p.clamp.angles_deg == (63.0, 64.0)
    assert p.clamp.preloads == (p.clamp.front_preload, p.clamp.rear_preload)
    assert all(4000.0 <= f <= 7000.0 for f in p.clamp.preloads)  # inside the paper's sweep


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_raises_naming_field(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(TowingParams(), **{name: value})


@pytest.mark.parametrize("name", NUMERIC)
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_raises_naming_field(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(TowingParams(), **{name: value})


@pytest.mark.parametrize("name", DAMPINGS)
def test_negative_damping_raises_zero_allowed(name: str) -> None:
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(TowingParams(), **{name: -1e-3})
    p = dataclasses.replace(TowingParams(), **{name: 0.0})
    assert getattr(p, name) == 0.0


def test_exponent_below_one_raises() -> None:
    with pytest.raises(ValueError, match="nose_tyre_exponent"):
        TowingParams(nose_tyre_exponent=0.9)
    assert TowingParams(nose_tyre_exponent=1.0).nose_tyre_exponent == 1.0


@pytest.mark.parametrize(
    "changes", [{"nose_tyre_stiffness": 1e300}, {"nose_tyre_stiffness": 1e-300}, {"nose_tyre_exponent": 1e3}]
)
def test_unrepresentable_nose_tyre_law_raises(changes: dict) -> None:
    """Finite, positive, but so extreme that C of F = C delta^n over- or underflows."""
    with pytest.raises(ValueError, match="nose_tyre_stiffness=.*nose_tyre_exponent="):
        TowingParams(**changes)


def test_nose_tyre_law_matches_table_1_stiffness() -> None:
    """The law's local stiffness n C delta^(n-1) at the unclamped static load is Table 1's 2e6 N/m."""
    p = TowingParams()
    coef, n, eta = p.nose_tyre_law()
    w_n = p.aircraft_mass * p.gravity * p.nose_gear_static_fraction + p.nose_wheel_mass * p.gravity
    delta = (w_n / coef) ** (1.0 / n)
    assert n * coef * delta ** (n - 1.0) == pytest.approx(2.0e6, rel=1e-12)
    assert eta == pytest.approx(800.0 / 2.0e6)


def test_clamp_must_be_clamp_params() -> None:
    with pytest.raises(ValueError, match="clamp"):
        TowingParams(clamp=(63.0, 64.0, 5000.0, 5000.0))  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["front_angle_deg", "rear_angle_deg"])
@pytest.mark.parametrize("value", [0.0, 90.0, 95.0, -5.0, math.nan, math.inf])
def test_clamp_angle_outside_open_interval_raises(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(ClampParams(), **{name: value})


@pytest.mark.parametrize("name", ["front_angle_deg", "rear_angle_deg"])
@pytest.mark.parametrize("value", [1e-6, 45.0, 89.999])
def test_clamp_angle_inside_interval_accepted(name: str, value: float) -> None:
    assert getattr(dataclasses.replace(ClampParams(), **{name: value}), name) == value


@pytest.mark.parametrize("name", ["front_preload", "rear_preload"])
@pytest.mark.parametrize("value", [0.0, -100.0, math.nan])
def test_clamp_non_positive_preload_raises(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(ClampParams(), **{name: value})


def test_frozen() -> None:
    p = TowingParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.tractor_mass = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.clamp.front_preload = 1.0  # type: ignore[misc]


def test_replace_leaves_original_untouched() -> None:
    p = TowingParams()
    q = dataclasses.replace(p, aircraft_mass=7.0e4)
    assert q.aircraft_mass == 7.0e4 and p.aircraft_mass == 6.0e4


def test_wheel_offsets() -> None:
    # front axle 0; rear axle a + b = 0.5 + 3.5; main gear a + c + l_n + l_m = 0.5 + 2 + 15 + 1
    assert TowingParams().wheel_offsets == pytest.approx((0.0, 4.0, 18.5), abs=1e-12)


def test_nose_gear_static_fraction() -> None:
    # moments about the main gear: N * (15 + 1) = W * 1
    assert TowingParams().nose_gear_static_fraction == pytest.approx(1.0 / 16.0, rel=1e-15)
    p = dataclasses.replace(TowingParams(), nose_wheel_to_aircraft_cg=12.0, main_gear_to_aircraft_cg=3.0)
    assert p.nose_gear_static_fraction == pytest.approx(3.0 / 15.0, rel=1e-15)
