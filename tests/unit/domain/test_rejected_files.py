"""Broken domain files are rejected with an error naming the file, variable and problem."""

from pathlib import Path

import pytest

from ozmimic.domain import DomainError, load_domain
from ozmimic.domain.loader import DOMAINS_DIR

MUSEUM = (DOMAINS_DIR / "museum.toml").read_text()


def write_variant(tmp_path: Path, old: str, new: str) -> Path:
    assert MUSEUM.count(old) == 1, old
    path = tmp_path / "broken.toml"
    path.write_text(MUSEUM.replace(old, new))
    return path


def rejected(path: Path) -> str:
    with pytest.raises(DomainError) as info:
        load_domain(path)
    message = str(info.value)
    assert str(path) in message
    return message


def test_the_unmodified_copy_loads(tmp_path: Path) -> None:
    path = tmp_path / "copy.toml"
    path.write_text(MUSEUM)
    assert load_domain(path).name == "museum"


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        # an observation context that is not a system act
        (
            'offer_more = { o_more = "noMore" }, offer_questions',
            'offer_moar = { o_more = "noMore" }, offer_questions',
            ["user act 'negate'", "'offer_moar'", "unknown act"],
        ),
        # a panel button for an act that does not exist
        (
            'act = "refuse_answer"',
            'act = "refuse_politely"',
            ["panel button 'refuse'", "unknown act 'refuse_politely'"],
        ),
        # the end act is not a system act
        ('end_act = "end"', 'end_act = "finish"', ["end_act", "unknown act 'finish'"]),
        # a CPD row keyed by an unknown summary act
        (
            '"present, true" = [0.10, 0.90]',
            '"presentation, true" = [0.10, 0.90]',
            ["variable 'g_more'", "unknown state 'presentation' of parent 'a'"],
        ),
    ],
)
def test_unknown_act(tmp_path: Path, old: str, new: str, expected: list[str]) -> None:
    message = rejected(write_variant(tmp_path, old, new))
    for part in expected:
        assert part in message


def test_row_not_summing_to_one(tmp_path: Path) -> None:
    message = rejected(
        write_variant(
            tmp_path,
            '"offer_more, true" = [0.15, 0.80, 0.05]',
            '"offer_more, true" = [0.15, 0.80, 0.15]',
        )
    )
    assert "variable 'u_more'" in message and "'offer_more, true'" in message
    assert "sum to 1.1, not 1" in message


def test_initial_distribution_not_summing_to_one(tmp_path: Path) -> None:
    message = rejected(write_variant(tmp_path, "initial = [0.8, 0.2]", "initial = [0.8, 0.3]"))
    assert "variable 'g_quest'" in message and "initial" in message and "not 1" in message


def test_negative_probability(tmp_path: Path) -> None:
    message = rejected(write_variant(tmp_path, '"false" = [0.70, 0.30]', '"false" = [1.30, -0.30]'))
    assert "variable 'o_att'" in message and "negative" in message


def test_missing_parent(tmp_path: Path) -> None:
    message = rejected(write_variant(tmp_path, 'parents = ["g_more"]', 'parents = ["g_interest"]'))
    assert "variable 'o_att'" in message and "missing parent 'g_interest'" in message


def test_missing_previous_slice_parent(tmp_path: Path) -> None:
    message = rejected(
        write_variant(tmp_path, 'parents = ["a", "prev.g_quest"]', 'parents = ["a", "prev.g_ques"]')
    )
    assert "variable 'g_quest'" in message and "missing parent 'prev.g_ques'" in message


def test_cycle(tmp_path: Path) -> None:
    # g_more <- u_more <- g_more inside one slice
    message = rejected(
        write_variant(
            tmp_path, 'parents = ["a", "prev.g_more"]', 'parents = ["a", "prev.g_more", "u_more"]'
        )
    )
    assert "cycle" in message
    assert "g_more -> u_more -> g_more" in message or "u_more -> g_more -> u_more" in message


def test_uncovered_cpd_row(tmp_path: Path) -> None:
    message = rejected(write_variant(tmp_path, '"*, false" = [0.90, 0.01, 0.09]\n', ""))
    assert "variable 'u_more'" in message and "no CPD row covers parents" in message


def test_ambiguous_cpd_rows(tmp_path: Path) -> None:
    message = rejected(
        write_variant(
            tmp_path,
            '"present, false" = [0.85, 0.15]',
            '"present, false" = [0.85, 0.15]\n"present, *" = [0.5, 0.5]',
        )
    )
    assert "variable 'g_quest'" in message and "both match" in message


def test_observation_mapping_to_unknown_state(tmp_path: Path) -> None:
    message = rejected(
        write_variant(
            tmp_path, 'default = { o_quest = "offTopic" }', 'default = { o_quest = "smallTalk" }'
        )
    )
    assert "user act 'ask_off-topic'" in message and "variable 'o_quest'" in message
    assert "unknown state 'smallTalk'" in message


def test_duplicate_shortcut(tmp_path: Path) -> None:
    message = rejected(write_variant(tmp_path, 'shortcut = "x"\n', 'shortcut = "p"\n'))
    assert "shortcut" in message and "'p'" in message


def test_learnable_clamped_model(tmp_path: Path) -> None:
    message = rejected(
        write_variant(
            tmp_path, 'parents = ["u_more"]\n', 'parents = ["u_more"]\nlearnable = true\n'
        )
    )
    assert "variable 'o_more'" in message and "cannot be learnable" in message


def test_not_toml(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("name = \n")
    assert "not valid TOML" in rejected(path)


def test_unknown_shipped_domain() -> None:
    with pytest.raises(DomainError, match=r"unknown domain 'zoo'.*museum"):
        load_domain("zoo")


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('supervised = "confirm"', 'supervised = "maybe"', "supervised must be"),
        ("countdown_seconds = 6", "countdown_seconds = 0", "countdown_seconds must be"),
        ("countdown_seconds = 6", 'countdown_seconds = "6"', "countdown_seconds must be"),
    ],
)
def test_supervised_settings_of_an_act(tmp_path: Path, old: str, new: str, expected: str) -> None:
    message = rejected(write_variant(tmp_path, old, new))
    assert expected in message and "system act" in message
