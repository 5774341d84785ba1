"""skillprior.names: feature names are written and read back by one pair of functions."""

import itertools

import pytest

from skillprior.names import AXES, KINDS, FeatureName, feature_name, parse_feature_name


def test_every_name_reads_back_as_written():
    for kind, obj, part, axis in itertools.product(KINDS, (1, 3, 12), (1, 2, 10), AXES):
        name = feature_name(kind, obj, part, axis)
        assert name == f"{kind}_o{obj}_p{part}_{axis}"
        assert parse_feature_name(name) == FeatureName(kind, obj, part, axis)


@pytest.mark.parametrize("bad", ["pos_o1_p1_w", "size_o1_p1_x", "pos_o0_p1_x", "pos_o1_p01_x",
                                 "pos_o1_p1_x ", "pos_o1_x"])
def test_names_it_does_not_write_are_refused(bad):
    with pytest.raises(ValueError, match="feature name: expected"):
        parse_feature_name(bad)


def test_writing_checks_kind_and_axis():
    with pytest.raises(ValueError, match="kind: expected one of"):
        feature_name("size", 1, 1, "x")
    with pytest.raises(ValueError, match="axis: expected one of"):
        feature_name("pos", 1, 1, "w")
