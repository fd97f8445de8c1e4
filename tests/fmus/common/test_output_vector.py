"""fmi2GetReal from the outputs a fast do_step left (SlaveBase._outvec) against the outputs
read one by one (the path without it): the same floats bit for bit, no -0 among them, for
the whole output list, a subset, a permutation and one output; and every call that may
change an output makes get_real read them afresh."""
import random
import struct

import pytest

from fmus.common.fmi_slave import SlaveBase
from tests.fmus.closed_loop import H, run


def _bits(values):
    return [struct.pack("<d", v) for v in values]


def _read_one_by_one(s, vrs):
    """get_real as without the vector: the plan over the attributes and getters."""
    saved, s._outvec = s._outvec, None
    try:
        return SlaveBase.get_real(s, vrs)
    finally:
        s._outvec = saved


def _output_refs(s):
    return [vr for vr, v in s.vars.items()
            if v.causality.name == "output" and type(v).__name__ == "Real"]


@pytest.fixture(scope="module")
def stepped():
    """The three fast slaves after 300 closed-loop steps (in contact by then)."""
    sl, rows, logged = run({}, 300, lambda sl: ())
    assert not logged
    return sl


@pytest.mark.parametrize("index", [0, 1, 2], ids=["plant", "controller", "environment"])
def test_the_vector_answers_what_the_outputs_read_one_by_one_answer(stepped, index):
    s = stepped[index]
    assert s._outvec is not None, f"{s.instance_name}'s fast step left no output vector"
    refs = _output_refs(s)
    rng = random.Random(index)
    shuffled = rng.sample(refs, len(refs))
    for vrs in (refs, refs[3:9], shuffled, [refs[-1]], refs[::-2]):
        got = s.get_real(list(vrs))
        want = _read_one_by_one(s, list(vrs))
        assert type(got) is list and all(type(v) is float for v in got)
        assert _bits(got) == _bits(want), (s.instance_name, vrs)
        assert not any(struct.pack("<d", v) == struct.pack("<d", -0.0) for v in got)
    # the answer is a copy: changing it changes nothing
    got = s.get_real(refs)
    got[0] = 1e300
    assert s.get_real(refs)[0] != 1e300


def test_a_mixed_list_reads_the_variables(stepped):
    """Outputs and an input in one list: no vector, the values one by one."""
    s = stepped[0]
    vr_of = {v.name: vr for vr, v in s.vars.items()}
    vrs = [vr_of["tip_x"], vr_of["tau1"], vr_of["energy"]]
    assert s.get_real(vrs) == [s.tip_x, s.tau1, s.energy]


@pytest.mark.parametrize("what", ["set input", "set parameter", "generic step",
                                  "restore state", "exit initialisation"])
def test_what_may_change_an_output_drops_the_vector(what):
    sl, _rows, logged = run({}, 5, lambda sl: ())
    env = sl[2]
    assert env._outvec is not None
    vr_of = {v.name: vr for vr, v in env.vars.items()}
    if what == "set input":
        # the environment's outputs follow its tip at once (feedthrough)
        before = env.get_real([vr_of["penetration"]])[0]
        env.set_real([vr_of["tip_y"]], [env.tip_y - 1e-3])
        assert env._outvec is None
        assert env.get_real([vr_of["penetration"]])[0] > before + 0.9e-3
    elif what == "set parameter":
        env.set_real([vr_of["mu"]], [env.mu])
        assert env._outvec is None
    elif what == "generic step":
        env.FAST_STEP = False
        assert env.do_step(5 * H, H)
        assert env._outvec is None
    elif what == "restore state":
        state = env._get_fmu_state()
        env._set_fmu_state(state)
        assert env._outvec is None
    else:
        env.exit_initialization_mode()
        assert env._outvec is None
