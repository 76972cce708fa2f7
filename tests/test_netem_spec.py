"""Network impairment specs and profiles: tc-netem text, TOML tables and files; errors name
the field, the direction or the file."""

from __future__ import annotations

import math
import re

import pytest

from common.errors import ConfigError
from netem import (
    NULL,
    NetemConfig,
    NetemError,
    NetemProfile,
    from_table,
    parse_profile,
    parse_spec,
)
from tests.test_netem import FULL

# --- the spec -----------------------------------------------------------------------------------


def test_parse_full_spec():
    cfg = parse_spec("delay=50ms,jitter=10ms,loss=5%,burst=4,dup=1%,reorder=2%,rate=1mbit,seed=3")
    assert cfg == NetemConfig(
        delay_ms=50.0,
        jitter_ms=10.0,
        loss=0.05,
        burst=4.0,
        dup=0.01,
        reorder=0.02,
        rate_bps=1e6,
        seed=3,
    )
    assert not cfg.is_null


@pytest.mark.parametrize(
    ("text", "field", "value"),
    [
        ("delay=0.05s", "delay_ms", 50.0),
        ("delay=500us", "delay_ms", 0.5),
        ("delay=50", "delay_ms", 50.0),
        ("Delay = 2 msec", "delay_ms", 2.0),
        ("jitter=1.5e3us", "jitter_ms", 1.5),
        ("loss=0.05", "loss", 0.05),
        ("loss=0.5%", "loss", 0.005),
        ("dup=100%", "dup", 1.0),
        ("rate=100kbit", "rate_bps", 1e5),
        ("rate=1Gbit", "rate_bps", 1e9),
        ("rate=1mbps", "rate_bps", 8e6),  # tc: bytes per second
        ("rate=2kbps", "rate_bps", 16e3),
        ("rate=9600", "rate_bps", 9600.0),
        ("rate=9600bit", "rate_bps", 9600.0),
        ("rate=1mbit,limit=500", "limit", 500),
        ("jitter=1ms,dist=uniform", "dist", "uniform"),
        ("seed=0", "seed", 0),
    ],
)
def test_parse_units(text, field, value):
    assert getattr(parse_spec(text), field) == pytest.approx(value)


@pytest.mark.parametrize("text", ["", "  ", "none", "OFF", "None"])
def test_null_words(text):
    cfg = parse_spec(text)
    assert cfg == NULL and cfg.is_null


def test_to_dict_and_to_spec_round_trip():
    cfg = parse_spec(FULL + ",dist=uniform,limit=50,seed=9")
    assert list(cfg.to_dict()) == [
        "delay_ms",
        "jitter_ms",
        "dist",
        "loss",
        "burst",
        "dup",
        "reorder",
        "rate_bps",
        "limit",
        "seed",
    ]
    assert parse_spec(cfg.to_spec()) == cfg
    assert from_table(cfg.to_dict()) == cfg
    assert from_table(NULL.to_dict()) == NULL
    assert cfg.to_spec() == (
        "delay=20ms,jitter=5ms,dist=uniform,loss=5%,burst=3,dup=1%,reorder=2%,rate=10mbit,"
        "limit=50,seed=9"
    )
    assert NULL.to_spec() == "none"
    assert NetemConfig(seed=3).is_null  # a seed alone impairs nothing


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("delay=-5ms", ["netem.delay", "'-5ms'"]),
        ("loss=150%", ["netem.loss", "'150%'"]),
        ("loss=100%", ["netem.loss", "'100%'"]),
        ("loss=5", ["netem.loss", "'5'", "use 5% or 0.05"]),
        ("dup=2", ["netem.dup", "use 5% or 0.05"]),
        ("loss=5x", ["netem.loss", "'5x'", "unit"]),
        ("latency=5ms", ["latency", "unknown key", "delay", "jitter", "reorder"]),
        ("delay=5parsecs", ["netem.delay", "'5parsecs'", "unit"]),
        ("delay=abc", ["netem.delay", "'abc'", "number"]),
        ("delay=", ["netem.delay", "''"]),
        ("jitter=inf", ["netem.jitter", "'inf'"]),
        ("delay50ms", ["'delay50ms'", "key=value"]),
        ("delay=5ms,delay=6ms", ["netem.delay", "twice", "'5ms'", "'6ms'"]),
        ("jitter=1ms,dist=pareto", ["netem.dist", "'pareto'", "normal", "uniform"]),
        ("loss=5%,burst=0.5", ["netem.burst", "'0.5'"]),
        ("loss=5%,burst=3pkt", ["netem.burst", "'3pkt'"]),
        ("burst=3", ["netem.burst", "loss"]),
        ("loss=60%,burst=1", ["netem.loss", "burst"]),
        ("rate=1mbits", ["netem.rate", "'1mbits'", "unit"]),
        ("rate=0bit", ["netem.rate", "'0bit'"]),
        ("rate=1mbit,limit=0", ["netem.limit", "'0'"]),
        ("rate=1mbit,limit=1.5", ["netem.limit", "'1.5'", "integer"]),
        ("seed=-1", ["netem.seed", "'-1'"]),
        ("reorder=60%", ["netem.reorder", "'60%'"]),
    ],
)
def test_bad_specs_name_the_field_and_value(text, needles):
    with pytest.raises(NetemError) as info:
        parse_spec(text)
    for needle in needles:
        assert needle in str(info.value)
    assert isinstance(info.value, ConfigError)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"delay_ms": -1.0}, "delay_ms"),
        ({"jitter_ms": math.nan}, "jitter_ms"),
        ({"delay_ms": math.inf}, "delay_ms"),
        ({"loss": 1.0}, "loss"),
        ({"dup": -0.1}, "dup"),
        ({"dist": "gamma"}, "dist"),
        ({"limit": True}, "limit"),
        ({"rate_bps": 0.0}, "rate_bps"),
        ({"loss": 0.1, "burst": 0.9}, "burst"),
    ],
)
def test_config_validates_itself(kwargs, needle):
    with pytest.raises(NetemError, match=needle):
        NetemConfig(**kwargs)


# --- TOML tables and profiles -------------------------------------------------------------------


def test_from_table_numbers_and_strings():
    assert from_table({"delay": "50ms", "loss": "5%", "rate": "1mbit"}) == NetemConfig(
        delay_ms=50.0, loss=0.05, rate_bps=1e6
    )
    assert from_table({"delay_ms": 50, "jitter": 2, "loss": 0.05, "rate_bps": 1e6}) == (
        NetemConfig(delay_ms=50.0, jitter_ms=2.0, loss=0.05, rate_bps=1e6)
    )
    assert from_table({"limit": 5, "rate": 1000, "seed": 2}).limit == 5
    assert from_table({}) == NULL


@pytest.mark.parametrize(
    ("table", "needles"),
    [
        ({"latency": "5ms"}, ["to_student.latency", "unknown key", "delay_ms"]),
        ({"delay": "5ms", "delay_ms": 5}, ["to_student.delay_ms", "to_student.delay"]),
        ({"delay_ms": "50ms"}, ["to_student.delay_ms", "'50ms'", "number"]),
        ({"loss": 5}, ["to_student.loss", "5", "0.05"]),
        ({"loss": True}, ["to_student.loss", "True"]),
        ({"delay": -3}, ["to_student.delay", "-3"]),
        ({"dist": 1}, ["to_student.dist"]),
        ({"limit": 2.5}, ["to_student.limit", "2.5"]),
        ({"loss": 0.05, "burst": 0.5}, ["to_student.burst", "0.5"]),
    ],
)
def test_from_table_errors_name_where_and_key(table, needles):
    with pytest.raises(NetemError) as info:
        from_table(table, "to_student")
    for needle in needles:
        assert needle in str(info.value)


def test_profile_one_spec_for_both_directions():
    prof = parse_profile(" delay=50ms, loss=5% ")
    assert prof.to_student == prof.to_teacher == NetemConfig(delay_ms=50.0, loss=0.05)
    assert prof.label == "delay=50ms,loss=5%"
    assert parse_profile("none") == NetemProfile(NULL, NULL, "none")
    assert parse_profile("").is_null


def test_profile_two_directions():
    prof = parse_profile("delay=50ms | delay=5ms")
    assert prof.to_student.delay_ms == 50.0 and prof.to_teacher.delay_ms == 5.0
    assert prof.label == "delay=50ms | delay=5ms"
    one_way = parse_profile("loss=2% | none")
    assert one_way.to_teacher.is_null and one_way.label == "loss=2% | none"
    assert parse_profile(one_way.label) == one_way
    assert parse_profile("delay=1ms | delay=1ms").label == "delay=1ms"
    assert set(prof.to_dict()) == {"label", "to_student", "to_teacher"}


def test_profile_errors_name_the_direction():
    with pytest.raises(NetemError, match=r"to_teacher\.delay.*'-1ms'"):
        parse_profile("delay=5ms | delay=-1ms")
    with pytest.raises(NetemError, match=re.escape("at most one '|'")):
        parse_profile("delay=1ms | delay=2ms | delay=3ms")


def test_profile_from_toml_tables(tmp_path):
    path = tmp_path / "wan.toml"
    path.write_text('label = "WAN"\n[to_student]\ndelay = "50ms"\nloss = "5%"\nburst = 3\n')
    prof = parse_profile(str(path))
    assert prof.to_student == NetemConfig(delay_ms=50.0, loss=0.05, burst=3.0)
    assert prof.to_teacher == NULL and prof.label == "WAN"
    path.write_text("[to_student]\ndelay_ms = 50\n[to_teacher]\ndelay_ms = 5\n")
    prof = parse_profile(str(path))
    assert (prof.to_student.delay_ms, prof.to_teacher.delay_ms) == (50.0, 5.0)
    assert prof.label == "delay=50ms | delay=5ms"
    path.write_text('to_teacher = "loss=1%"\n')
    prof = parse_profile(str(path))
    assert prof.to_student == NULL and prof.to_teacher == NetemConfig(loss=0.01)


def test_profile_from_flat_toml(tmp_path):
    path = tmp_path / "lossy.toml"
    path.write_text('delay = "20ms"\njitter_ms = 4\ndist = "uniform"\nloss = 0.01\n')
    prof = parse_profile(str(path))
    assert prof.to_student == prof.to_teacher == NetemConfig(20.0, 4.0, "uniform", 0.01)
    assert prof.label == "delay=20ms,jitter=4ms,dist=uniform,loss=1%"


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("delay = [", ["bad.toml", "TOML"]),
        ("[to_teacher]\nlatency = 3\n", ["bad.toml", "to_teacher.latency", "unknown key"]),
        ('delay = "5ms"\n[to_student]\nloss = 0.1\n', ["bad.toml", "delay", "top-level"]),
        ("label = 3\n", ["bad.toml", "label"]),
        ("[to_student]\nloss = 5\n", ["bad.toml", "to_student.loss"]),
    ],
)
def test_bad_toml_profiles_name_the_file(tmp_path, text, needles):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(NetemError) as info:
        parse_profile(str(path))
    for needle in needles:
        assert needle in str(info.value)


def test_missing_toml_profile_names_the_file(tmp_path):
    with pytest.raises(NetemError, match="nothere.toml"):
        parse_profile(str(tmp_path / "nothere.toml"))
