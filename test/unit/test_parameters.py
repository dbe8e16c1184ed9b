"""Parameter rows (hrp2_description.parameters): checks, messages, help table."""

import math

import pytest

from hrp2_description.parameters import Param, ParameterError, help_text

TIMEOUT = Param('timeout_s', 0.5, 'wait', 's', 0.01, 60.0)


@pytest.mark.parametrize('value', [-1.0, 0.0, 60.5, math.nan, math.inf, 'x', True, [1.0]])
def test_values_outside_the_row_are_refused_with_the_range(value):
    with pytest.raises(ParameterError, match='0.01 to 60 s'):
        TIMEOUT.check(value)


def test_an_integer_is_a_valid_double_and_stays_an_integer_elsewhere():
    assert TIMEOUT.check(2) == 2.0 and isinstance(TIMEOUT.check(2), float)
    count = Param('n', 3, 'count', '', 1, 10)
    assert count.check(4) == 4
    with pytest.raises(ParameterError, match='must be of type int'):
        count.check(4.0)
    with pytest.raises(ParameterError):
        Param('flag', True, 'flag').check(1)


def test_choices_and_string_lists():
    scenario = Param('scenario', 'stand', 'world', choices=('stand', 'pivot'))
    assert scenario.check('pivot') == 'pivot'
    with pytest.raises(ParameterError, match='one of stand, pivot'):
        scenario.check('fly')
    topics = Param('exclude', [''], 'topics')
    assert topics.check(('/a', '/b')) == ['/a', '/b']
    with pytest.raises(ParameterError):
        topics.check([1, 2])


def test_descriptor_carries_the_range_and_the_help_lists_every_row():
    d = TIMEOUT.descriptor()
    assert d.read_only and '[s]' in d.description
    assert d.floating_point_range[0].from_value == 0.01
    assert d.floating_point_range[0].to_value == 60.0
    text = help_text([TIMEOUT, Param('scenario', 'stand', 'world', choices=('stand',))])
    assert 'timeout_s' in text and 'double' in text and '0.01 to 60 s' in text
    assert 'scenario' in text and 'one of stand' in text
