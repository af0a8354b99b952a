"""Every public parameter of the solve/circuit API is documented (numpydoc), with SI units,
and the docstring examples run."""

import doctest
import inspect

import pytest
import selfsense.circuit
import selfsense.solve
from selfsense import Circuit, Supply, forward, solve_capacitance, solve_condition

UNITS = ("ohm", "F", "Hz", "V", "A", "dimensionless", "rad")


@pytest.mark.parametrize("obj", [Circuit, Supply, forward, solve_capacitance, solve_condition])
def test_parameters_are_documented(obj):
    doc = inspect.getdoc(obj)
    assert "Parameters\n----------" in doc
    section = doc.split("Parameters\n----------", 1)[1]
    for name in inspect.signature(obj).parameters:
        assert f"\n{name} :" in "\n" + section, f"{obj.__name__}: parameter {name!r} undocumented"


@pytest.mark.parametrize("field", ["rm", "ct", "rs", "rp"])
def test_circuit_fields_state_their_unit(field):
    doc = inspect.getdoc(Circuit)
    line = doc.split(f"\n{field} :", 1)[1].split("\n")[1]
    assert any(u in line for u in UNITS), line


@pytest.mark.parametrize("module", [selfsense.circuit, selfsense.solve])
def test_docstring_examples_run(module):
    res = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted > 0
