"""The plain back end's stepping-loop ports (pztsim/plain.py ``reader``/``writer``, the components' own in
fmu_common/component.py and pztctl): for every project component, any block of outputs in any order reads
what get_port reads, and a block of inputs sets what set_port sets, the non-finite latch included."""

import math

import pytest

from pztsim.errors import FmuError
from pztsim.plain import PlainInstance, component_variables
from pztsim.registry import FMUS

H = 0.0025


def _stepped(fmu, steps=260):
    """An instance of ``fmu`` after ``steps`` steps with moving inputs (past the references' 0.5 s dwell)."""
    inst = PlainInstance(fmu, fmu)
    inst.instantiate(0.0)
    inst.exit_initialization()
    ins = component_variables(fmu, "input")
    for k in range(steps):
        if ins:
            inst.set_port(inst.real_port(ins), [1e-6 * (k + 1) * (i + 1) for i in range(len(ins))])
        inst.step(k * H, H)
    return inst


def _blocks(names):
    return [names, names[::-1], names[:1], names[-1:], names[1:3], names[::2]]


@pytest.mark.parametrize("fmu", sorted(FMUS))
def test_a_reader_reads_what_get_port_reads(fmu):
    inst = _stepped(fmu)
    outs = component_variables(fmu, "output")
    for block in _blocks(outs):
        port = inst.real_port(block)
        read = inst.reader(port)
        assert read() == inst.get_port(port) == read(), block
        assert all(type(v) is float for v in read()), block  # Integer outputs as floats too
    # an input among the outputs: the checked path
    ins = component_variables(fmu, "input")
    if ins:
        port = inst.real_port([outs[0], ins[0]])
        assert inst.reader(port)() == inst.get_port(port)


def test_a_reader_refuses_a_non_finite_output_as_get_port_does():
    inst = _stepped("PZTStage")
    inst.c.model.v = math.nan
    port = inst.real_port(["x", "v"])
    with pytest.raises(FmuError, match="non-finite value among"):
        inst.reader(port)()
    with pytest.raises(FmuError, match="non-finite value among"):
        inst.get_port(port)


@pytest.mark.parametrize("fmu", sorted(f for f in FMUS if component_variables(f, "input")))
def test_a_writer_sets_what_set_port_sets(fmu):
    a, b = _stepped(fmu), _stepped(fmu)
    ins = component_variables(fmu, "input")
    for values in ([2e-6 * (i + 1) for i in range(len(ins))], [math.inf] + [0.5] * (len(ins) - 1),
                   [1e-6] * len(ins)):
        for block in _blocks(ins):
            vals = values[:len(block)]
            a.set_port(a.real_port(block), vals)
            b.writer(b.real_port(block))(vals)
            assert a.c.inputs == b.c.inputs and a.c.bad_input == b.c.bad_input, (block, vals)
    assert a.c.bad_input is not None  # the latch is set by the non-finite value, and kept
    outs = a.real_port(component_variables(fmu, "output"))
    assert a.get_port(outs) == b.get_port(outs)
