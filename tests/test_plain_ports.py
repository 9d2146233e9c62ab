"""The plain back end's stepping-loop ports (pztsim/plain.py ``reader``/``writer``, the components' own in
fmu_common/component.py and pztctl): for every project component, any block of outputs in any order reads
what get_port reads, and a block of inputs sets what set_port sets, the non-finite latch included."""

import itertools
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


def _blocks_in_every_order(names):
    """Every block of ``names`` (1 .. all of them) in every order."""
    return [block for k in range(1, len(names) + 1) for block in itertools.permutations(names, k)]


def test_the_plant_reader_reads_what_get_output_reads_for_every_block_in_any_order_and_after_a_restore():
    """StageComponent.reader (plant_src, generated per block): every block of outputs in every order gives
    get_output's values bit for bit (x the noisy, quantized encoder reading, F_friction the force at the
    state, substeps an int), through PlainInstance as get_port; a reader made before set_state reads the
    restored model (set_state replaces it)."""
    inst = PlainInstance("PZTStage", "PZTStage")
    inst.instantiate(0.0, {"encoder_noise": 3e-9, "encoder_resolution": 1e-9, "noise_seed": 7})
    inst.exit_initialization()
    c = inst.c
    outs = component_variables("PZTStage", "output")
    blocks = _blocks_in_every_order(outs)
    assert len(blocks) == 1956
    readers = {block: (c.reader(block), inst.reader(inst.real_port(block))) for block in blocks}

    def check():
        expected = {n: c.get_output(n) for n in outs}
        for block, (read, get) in readers.items():
            values = read()
            assert [repr(v) for v in values] == [repr(expected[n]) for n in block], block
            assert [type(v) for v in values] == [type(expected[n]) for n in block], block
            assert get() == inst.get_port(inst.real_port(block)) == [float(v) for v in values], block
        return expected

    k, saved, at_save = 0, None, None
    for u in [0.0, 40.0, 5.0, -40.0, -3.0, 60.0]:  # drive, stick-slip at small |u|, reversals
        for _ in range(80):
            inst.set_port(("u", "F_ext"), [u, 0.0])
            inst.step(k * H, H)
            k += 1
        expected = check()
        if saved is None and expected["v"] != 0.0 and expected["substeps"] > 1:
            saved, at_save = c.get_state(), expected
    assert saved is not None and len({repr(check()[n]) for n in ("x", "x_true")}) == 2  # noise and quantizer act
    model = c.model
    c.set_state(saved)
    assert c.model is not model
    assert check() == at_save
    inst.step(k * H, H)  # stepping on from the restored state
    check()
