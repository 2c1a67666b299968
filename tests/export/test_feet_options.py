"""The planting options command's option parsing (the scoring itself runs on the dataset)."""

import pytest
from flag_avatar.evaluate.feet_options import parse_options
from flag_avatar.feet.plant import FEET_DEFAULTS


def test_options_are_read_by_field_name_with_the_rest_at_the_defaults():
    assert parse_options("") == FEET_DEFAULTS
    o = parse_options("contact_on=0.5, max_slip=0.2")
    assert (o.contact_on, o.max_slip, o.drop_time) == (0.5, 0.2, FEET_DEFAULTS.drop_time)


@pytest.mark.parametrize(("text", "says"), [("contact=0.5", "unknown option 'contact'"),
                                            ("max_slip=far", "expected max_slip=<number>"),
                                            ("max_slip", "expected max_slip=<number>")])
def test_a_bad_option_is_named(text, says):
    with pytest.raises(ValueError, match=says):
        parse_options(text)
