"""Alarm rules as typed records: defaults, stored overrides, and refused changes."""

from __future__ import annotations

import pytest

from backend.services import alarm_rules
from backend.services.alarm_rules import DEFAULT, DEFAULT_RULES, validate


def test_the_json_of_the_defaults_keeps_its_shape() -> None:
    assert set(DEFAULT_RULES) == {"ae_high_wear", "ae_elevated", "residual", "drift"}
    assert DEFAULT_RULES["ae_high_wear"] == {
        "enabled": True,
        "severity": "alarm",
        "n": 3,
        "m": 5,
        "k": 3,
        "limit": 5.0,
        "confidence": 0.95,
    }
    assert DEFAULT_RULES["drift"]["parameters"] == ["F_c", "sigma", "m_L", "J_total", "m_eq"]


def test_stored_overrides_merge_over_the_defaults_with_their_types() -> None:
    rules = DEFAULT.merged({"ae_high_wear": {"limit": 6}, "drift": {"parameters": ["F_c"]}})
    assert rules.ae_high_wear.limit == 6.0 and isinstance(rules.ae_high_wear.limit, float)
    assert rules.ae_high_wear.n == 3  # untouched settings keep the default
    assert rules.drift.parameters == ("F_c",)
    assert rules.ae_elevated == DEFAULT.ae_elevated
    # a setting a rule no longer has (an old database) is left out, not an error
    assert DEFAULT.merged({"residual": {"gone": 1}}).residual == DEFAULT.residual


@pytest.mark.parametrize(
    ("patch", "words"),
    [
        ({"vibes": {"limit": 2.0}}, "unknown rule 'vibes'"),
        ({"ae_high_wear": {"colour": "red"}}, "no setting 'colour'"),
        ({"ae_high_wear": {"n": 9, "m": 5}}, "ae_high_wear"),
        ({"ae_high_wear": {"limit": "high"}}, "ae_high_wear.limit must be float"),
        ({"ae_high_wear": {"enabled": 1}}, "ae_high_wear.enabled must be bool"),
        ({"ae_elevated": {"confidence": 0.4}}, "confidence must be in [0.5, 1)"),
        ({"residual": {"factor": -1.0}}, "factor must be > 0"),
        ({"drift": {"parameters": [1, 2]}}, "drift.parameters must be tuple"),
        ({"drift": "off"}, "must be an object"),
    ],
)
def test_a_wrong_change_is_refused_naming_it(patch: dict, words: str) -> None:
    with pytest.raises(ValueError, match=None) as err:
        validate(patch)
    assert words in str(err.value)


def test_a_valid_change_comes_back_in_the_rules_types() -> None:
    assert validate({"ae_high_wear": {"limit": 6, "n": 2}}) == {
        "ae_high_wear": {"limit": 6.0, "n": 2}
    }
    assert validate({"drift": {"parameters": ("F_c",)}}) == {"drift": {"parameters": ["F_c"]}}
    assert isinstance(alarm_rules.DEFAULT.residual.debounce().n, int)
