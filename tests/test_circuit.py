import math

import pytest
from selfsense import Circuit, SelfsenseError, Supply
from selfsense.errors import ParameterTypeError


@pytest.mark.parametrize("field", ["rm", "ct", "rs", "rp"])
@pytest.mark.parametrize("bad", [-1.0, math.nan, -math.inf])
def test_circuit_rejects_bad_values_naming_the_field(field, bad):
    kw = {"rm": 31.1e3, "ct": 220e-12, "rs": 1.0, "rp": 1e9}
    kw[field] = bad
    with pytest.raises(ValueError, match=rf"^{field} = ") as e:
        Circuit(**kw)
    assert isinstance(e.value, SelfsenseError)


@pytest.mark.parametrize("field", ["rm", "ct", "rp"])
def test_zero_is_rejected_where_the_field_must_be_positive(field):
    kw = {"rm": 31.1e3, "ct": 220e-12, "rs": 1.0, "rp": 1e9}
    kw[field] = 0.0
    with pytest.raises(ValueError, match=rf"requires 0 < {field}"):
        Circuit(**kw)


def test_infinite_rm_ct_rs_rejected_but_infinite_rp_is_lossless():
    for field in ("rm", "ct", "rs"):
        kw = {"rm": 31.1e3, "ct": 220e-12, "rs": 1.0}
        kw[field] = math.inf
        with pytest.raises(ValueError, match=rf"^{field} = inf"):
            Circuit(**kw)
    assert Circuit(31.1e3, 220e-12, 0.0, math.inf).rp_or_inf == math.inf
    assert Circuit(31.1e3, 220e-12).rp_or_inf == math.inf


@pytest.mark.parametrize("field", ["rps", "rpp", "cf"])
def test_supply_rejects_bad_values_naming_the_field(field):
    kw = {"rps": 70.7, "rpp": 6.4e9, "cf": 3e-9}
    kw[field] = -1.0
    with pytest.raises(ValueError, match=rf"^{field} = -1"):
        Supply(**kw)
    kw[field] = math.nan
    with pytest.raises(ValueError, match=rf"^{field} = NaN"):
        Supply(**kw)


def test_supply_limits():
    assert Supply(0.0, math.inf, 1e-9).rpp == math.inf  # no bleeder, no series resistance
    with pytest.raises(ValueError, match="^cf = inf"):
        Supply(1.0, 1e9, math.inf)


def test_non_numbers_are_a_type_error_naming_the_field():
    with pytest.raises(
        ParameterTypeError, match='^ct: expected a number, got the string "big"$'
    ) as e:
        Circuit(1e3, "big")
    assert e.value.parameter == "ct"
    with pytest.raises(ParameterTypeError, match="^rs: expected a number, got a bool$"):
        Circuit(1e3, 1e-10, True)


def test_presets_hold_the_documented_values():
    b = Circuit.authors_board()
    assert (b.rm, b.ct, b.rs, b.rp) == (31.1e3, 220e-12, 1.0, None)
    a = Supply.authors_matlab()
    assert (a.rps, a.rpp, a.cf, a.r_source) == (70.742, 6.435e9, 3000e-12, math.inf)
    assert Supply.authors_firmware() == a  # the earlier name of the same constants
    for preset in (Supply.trek_50_12, Supply.emco_c80):
        assert "ESTIMATE" in preset.__doc__
        s = preset()
        assert s.cf > 0 and s.rpp > 0


def test_frozen():
    with pytest.raises(AttributeError):
        Circuit.authors_board().rm = 1.0
